//! `inertiad decode`: decode a candump log (or standard input) with DBC
//! files, like `candump can0 | cantools decode`.
//!
//! The text mode prints what `cantools decode` (version 45) prints with the
//! same options for the same input, line for line (`tests/decode.rs` runs
//! both): each input line as read, and after a frame ` ::` and the message
//! with its signals in payload order, value-table names, units; cantools'
//! wording for unknown IDs, wrong lengths and multiplexor values that select
//! nothing; lines that are not frames are echoed. Differences on purpose: a
//! frame is looked up by its identifier *and* its width (cantools ignores
//! whether an ID is extended), several DBC files may be given, and without
//! strict a signal is decoded from its own bits (cantools lays overlapping
//! signals end to end, or fails with "unpacking failed").
//!
//! `--json` writes one object per frame (see [`format::json_line`]).

mod binary;
mod cantools_line;
mod checks;
mod format;

use super::ShellError;
use super::load;
use crate::candump::{
    BoundedLine, Line, MAX_LINE_LEN, parse_line, parse_screen_line, read_line_bounded,
};
use crate::codec::{Database, DbcErrors, LengthPolicy, LoadOptions, SignalValue};
use crate::frame::{CanFrame, FrameKind};
use crate::logs::LogFormat;
use crate::logs::asc::{AscLine, AscParser};
use crate::logs::trc::{TrcLine, TrcParser};
use format::{JsonFrame, JsonNames, JsonResult, TextStyle};
use std::io::{self, BufReader, Read, Write};
use std::path::PathBuf;

/// How `decode` runs.
#[derive(Debug, Clone)]
pub struct DecodeOptions {
    /// DBC files, tried in order for each frame.
    pub dbc: Vec<PathBuf>,
    /// The log (`None` or `-`: standard input).
    pub log: Option<PathBuf>,
    /// The log's format (default: a file's by its extension, standard
    /// input's candump).
    pub format: Option<LogFormat>,
    /// One JSON object per frame instead of cantools' text.
    pub json: bool,
    /// cantools' `--single-line`.
    pub single_line: bool,
    /// cantools' `--no-decode-choices`: numbers instead of value-table names.
    pub no_decode_choices: bool,
    /// cantools' `--no-strict`: load DBCs with overlapping signals or
    /// signals past the message end (with a warning each), and decode
    /// frames shorter (the signals they hold) or longer than the message.
    pub no_strict: bool,
    /// With `json`: the configuration whose inputs' E2E and SecOC
    /// verdicts each frame gets.
    pub config: Option<PathBuf>,
    /// The secured inputs' SecOC key file.
    pub secoc_key: Option<PathBuf>,
    /// The trip counter the log's senders used.
    pub secoc_trip: u16,
}

/// Bad lines reported one by one before only counting them.
const BAD_LINES_SHOWN: u64 = 10;

/// Run `decode`.
pub fn run(opts: &DecodeOptions) -> Result<(), ShellError> {
    let options = LoadOptions {
        strict: !opts.no_strict,
    };
    let mut dbs = Vec::with_capacity(opts.dbc.len());
    for path in &opts.dbc {
        let loaded = load::dbc_with(path, options)?;
        // As many as the loader keeps of its errors, then a count: a file
        // of thousands of overlapping signals must not flood the terminal.
        for w in loaded.warnings.iter().take(DbcErrors::KEPT) {
            eprintln!("inertiad decode: warning: {w}");
        }
        if let Some(more) = loaded.warnings.len().checked_sub(DbcErrors::KEPT)
            && more > 0
        {
            eprintln!(
                "inertiad decode: warning: {}: ... and {more} more warnings",
                path.display()
            );
        }
        dbs.push(loaded.database);
    }
    let checks = match (&opts.config, opts.json) {
        (Some(path), true) => {
            let lc = load::config_from(path)?;
            let (input_db, output_db) = load::dbcs(&lc)?;
            let keys = match &opts.secoc_key {
                Some(k) => {
                    let mut keys = load::secoc_keys(&lc.config, load::SecOcKeySource::File(k))?;
                    keys.trip = opts.secoc_trip;
                    Some(keys)
                }
                None => None,
            };
            Some(std::cell::RefCell::new(
                checks::Checks::new(&lc.config, input_db, &output_db, keys.as_ref())
                    .map_err(|e| ShellError::Config(format!("{}: {e}", path.display())))?,
            ))
        }
        (Some(_), false) => {
            return Err(ShellError::Data(
                "decode: --config gives the E2E and SecOC verdicts of --json only".into(),
            ));
        }
        (None, _) => None,
    };
    let stdin = opts.log.as_ref().is_none_or(|p| p.as_os_str() == "-");
    let source = if stdin {
        "<stdin>".to_owned()
    } else {
        opts.log
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    };
    let input: Box<dyn Read> = match &opts.log {
        Some(p) if !stdin => Box::new(std::fs::File::open(p).map_err(|e| {
            let message = format!("{}: cannot open: {e}", p.display());
            if e.kind() == io::ErrorKind::NotFound {
                ShellError::Missing(message)
            } else {
                ShellError::Data(message)
            }
        })?),
        _ => Box::new(io::stdin()),
    };
    let format = match &opts.log {
        Some(p) if !stdin => load::log_format(p, opts.format),
        _ => opts.format.unwrap_or(LogFormat::Candump),
    };
    // A binary log has no lines: its frames are decoded from the candump
    // lines they would be, the bad records reported and counted here.
    let binary_bad = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let input: Box<dyn Read> = match format {
        LogFormat::Mf4 => Box::new(binary::CandumpLines::new(
            binary::records(input, opts.log.as_deref().filter(|_| !stdin), format)?,
            source.clone(),
            std::rc::Rc::clone(&binary_bad),
        )),
        _ => input,
    };
    let reader = BufReader::with_capacity(1 << 16, input);
    let bad = if format == LogFormat::Blf {
        let records = crate::logs::Reader::new(format, reader);
        decode_records(
            &dbs,
            records,
            &mut io::stdout().lock(),
            opts,
            (&source, checks.as_ref()),
        )?
    } else {
        let mut parser = InputParser::new(format);
        decode_stream(
            &dbs,
            reader,
            &mut io::stdout().lock(),
            opts,
            (&source, &mut parser, checks.as_ref()),
        )?
    };
    let bad = bad + binary_bad.get();
    if let Some(c) = &checks {
        let c = c.borrow();
        if c.secured > 0 {
            eprintln!(
                "inertiad decode: SecOC: {} of {} secured frames failed verification",
                c.failed, c.secured
            );
        }
    }
    if bad > BAD_LINES_SHOWN {
        eprintln!("inertiad decode: {source}: {bad} lines could not be read");
    }
    Ok(())
}

/// Output is written in blocks of about this size, and whenever the input
/// has nothing more ready (so that `candump can0 | inertiad decode` shows
/// each frame as it comes).
const OUTPUT_BLOCK: usize = 1 << 16;

/// Decodes every line of `reader` to `out`; returns the number of lines
/// that could not be read as frames (reported on standard error).
fn decode_stream<R: Read>(
    dbs: &[Database],
    mut reader: BufReader<R>,
    out: &mut impl Write,
    opts: &DecodeOptions,
    (source, parser, checks): (
        &str,
        &mut InputParser,
        Option<&std::cell::RefCell<checks::Checks>>,
    ),
) -> Result<u64, ShellError> {
    let names = json_names(dbs, opts);
    let emitter = Emitter::new(dbs, &names, opts, checks);
    let mut raw = Vec::with_capacity(256);
    let mut line_out = Vec::with_capacity(OUTPUT_BLOCK + 4096);
    let mut values: Vec<SignalValue> = Vec::with_capacity(64);
    let mut line_no = 0usize;
    let mut bad = 0u64;
    loop {
        // Before a read that may wait: out with what is decoded.
        let due =
            line_out.len() >= OUTPUT_BLOCK || (reader.buffer().is_empty() && !line_out.is_empty());
        if due {
            flush(out, &mut line_out)?;
        }
        let read = read_line_bounded(&mut reader, &mut raw, MAX_LINE_LEN)
            .map_err(|e| ShellError::Data(format!("{source}:{}: cannot read: {e}", line_no + 1)))?;
        line_no += 1;
        match read {
            BoundedLine::End => break,
            BoundedLine::Line => {}
            // Skipped whole, not echoed: it is not held.
            BoundedLine::TooLong => {
                bad += 1;
                if bad <= BAD_LINES_SHOWN {
                    eprintln!(
                        "inertiad decode: {source}:{line_no}: longer than {MAX_LINE_LEN} bytes, skipped"
                    );
                }
                continue;
            }
        }
        // As cantools: the line without its line break (\r and \n at either end).
        let line = trim_breaks(&raw);
        match parser.read_frame(line, line_no) {
            LineKind::Frame {
                stamp,
                interface,
                frame,
            } => {
                let seen = Seen {
                    stamp,
                    interface,
                    id: frame.id,
                    extended: frame.extended,
                    remote: frame.kind == FrameKind::Remote,
                    error: frame.kind == FrameKind::Error,
                    data: frame.data(),
                };
                emitter.emit(&seen, line, &mut values, &mut line_out);
            }
            LineKind::Other => {
                if !opts.json {
                    line_out.extend_from_slice(line);
                    line_out.push(b'\n');
                }
            }
            // A line cantools reads as a frame that no CAN frame can be
            // (more than 8 classic bytes, an FD length FD lacks, a 3-digit
            // ID above 0x7FF): decoded as `cantools decode` decodes it.
            LineKind::Bad(reason) => {
                let Some(loose) = cantools_line::parse(line) else {
                    bad += 1;
                    if bad <= BAD_LINES_SHOWN {
                        eprintln!("inertiad decode: {source}:{line_no}: {reason}");
                    }
                    if !opts.json {
                        line_out.extend_from_slice(line);
                        line_out.push(b'\n');
                    }
                    continue;
                };
                let seen = Seen {
                    stamp: loose.stamp,
                    interface: loose.interface,
                    id: loose.id,
                    extended: loose.extended,
                    remote: loose.remote,
                    error: loose.error,
                    data: &loose.data,
                };
                emitter.emit(&seen, line, &mut values, &mut line_out);
            }
        }
    }
    flush(out, &mut line_out)?;
    Ok(bad)
}

/// Decodes every frame of a binary log (BLF) to `out`, each shown as the
/// `candump -l` line that holds it (its stamp to the microsecond when it is
/// a whole one, else to the nanosecond), so that the output is what the
/// log's candump form gives; returns the number of parts that could not be
/// read (reported on standard error, with where they are).
fn decode_records(
    dbs: &[Database],
    records: crate::logs::Reader<impl io::BufRead>,
    out: &mut impl Write,
    opts: &DecodeOptions,
    (source, checks): (&str, Option<&std::cell::RefCell<checks::Checks>>),
) -> Result<u64, ShellError> {
    use crate::candump::{StampPrecision, format_record};
    use crate::logs::ReadError;
    let names = json_names(dbs, opts);
    let emitter = Emitter::new(dbs, &names, opts, checks);
    let mut line_out = Vec::with_capacity(OUTPUT_BLOCK + 4096);
    let mut values: Vec<SignalValue> = Vec::with_capacity(64);
    let mut line = String::with_capacity(256);
    let mut bad = 0u64;
    for item in records {
        let mut record = match item {
            Ok(r) => r,
            Err(ReadError::Io { source: e, .. }) => {
                return Err(ShellError::Data(format!("{source}: cannot read: {e}")));
            }
            Err(e) => {
                bad += 1;
                if bad <= BAD_LINES_SHOWN {
                    eprintln!("inertiad decode: {source}: {e}");
                }
                continue;
            }
        };
        let (precision, digits) = if record.t_ns % 1000 == 0 {
            (StampPrecision::Micros, 6)
        } else {
            (StampPrecision::Nanos, 9)
        };
        // The line as candump logs it, without the direction `-x` adds.
        record.direction = None;
        line.clear();
        format_record(&mut line, &record, precision);
        let frame = &record.frame;
        let seen = Seen {
            stamp: Some((record.t_ns, digits)),
            interface: record.interface.as_str(),
            id: frame.id,
            extended: frame.extended,
            remote: frame.kind == FrameKind::Remote,
            error: frame.kind == FrameKind::Error,
            data: frame.data(),
        };
        emitter.emit(
            &seen,
            line.trim_end().as_bytes(),
            &mut values,
            &mut line_out,
        );
        if line_out.len() >= OUTPUT_BLOCK {
            flush(out, &mut line_out)?;
        }
    }
    flush(out, &mut line_out)?;
    Ok(bad)
}

/// A frame as read from a line: a CAN frame, or what cantools' reader
/// takes for one ([`cantools_line`]).
struct Seen<'a> {
    stamp: Option<(u64, u8)>,
    interface: &'a str,
    id: u32,
    /// Looked up as a 29-bit identifier.
    extended: bool,
    remote: bool,
    error: bool,
    data: &'a [u8],
}

/// What decodes and writes a frame's output.
struct Emitter<'a> {
    dbs: &'a [Database],
    /// Per database, per message: its names escaped for JSON.
    names: &'a [Vec<JsonNames>],
    policy: LengthPolicy,
    style: TextStyle,
    json: bool,
    /// The configured inputs' E2E and SecOC verdicts (`--config`).
    checks: Option<&'a std::cell::RefCell<checks::Checks>>,
}

/// Per database, per message: its names escaped for JSON (none without
/// `--json`).
fn json_names(dbs: &[Database], opts: &DecodeOptions) -> Vec<Vec<JsonNames>> {
    if opts.json {
        dbs.iter()
            .map(|db| db.messages().iter().map(JsonNames::new).collect())
            .collect()
    } else {
        Vec::new()
    }
}

impl<'a> Emitter<'a> {
    /// The emitter the options ask for, over `dbs` and their [`json_names`].
    fn new(
        dbs: &'a [Database],
        names: &'a [Vec<JsonNames>],
        opts: &DecodeOptions,
        checks: Option<&'a std::cell::RefCell<checks::Checks>>,
    ) -> Self {
        Self {
            dbs,
            names,
            policy: if opts.no_strict {
                LengthPolicy::LENIENT
            } else {
                LengthPolicy::EXACT
            },
            style: TextStyle {
                single_line: opts.single_line,
                choices: !opts.no_decode_choices,
            },
            json: opts.json,
            checks,
        }
    }
}

impl Emitter<'_> {
    /// Decodes `f` (read from `line`) and appends its output to `line_out`.
    fn emit(
        &self,
        f: &Seen<'_>,
        line: &[u8],
        values: &mut Vec<SignalValue>,
        line_out: &mut Vec<u8>,
    ) {
        let found = (!f.error)
            .then(|| {
                self.dbs.iter().enumerate().find_map(|(d, db)| {
                    let i = db.message_index(f.id, f.extended)?;
                    Some((d, i, &db.messages()[i]))
                })
            })
            .flatten();
        let result = found.map(|(d, i, msg)| {
            (
                (d, i),
                msg,
                msg.decode_values_with(f.data, self.policy, self.style.choices, values),
            )
        });
        if self.json {
            let jf = JsonFrame {
                stamp: f.stamp,
                interface: f.interface,
                id: f.id,
                extended: f.extended,
                remote: f.remote,
            };
            let r = match &result {
                _ if f.error => JsonResult::ErrorFrame,
                None => JsonResult::Unknown,
                Some(((d, i), msg, Ok(()))) => {
                    JsonResult::Decoded(msg, &self.names[*d][*i], values)
                }
                Some(((d, i), msg, Err(e))) => JsonResult::Failed(msg, &self.names[*d][*i], e),
            };
            format::json_line(line_out, &jf, &r, self.style.choices);
            if let Some(c) = self.checks
                && !f.error
                && !f.remote
            {
                // Before the line's closing brace.
                line_out.truncate(line_out.len() - 2);
                c.borrow_mut().append(f.id, f.extended, f.data, line_out);
                line_out.extend_from_slice(b"}\n");
            }
        } else {
            line_out.extend_from_slice(line);
            // cantools skips error frames: the line alone.
            if !f.error {
                line_out.extend_from_slice(b" ::");
                match &result {
                    None => format::text_unknown(line_out, f.id),
                    Some((_, msg, Ok(()))) => {
                        format::text_message(line_out, msg, values, self.style);
                    }
                    Some((_, msg, Err(e))) => format::text_error(line_out, msg, e),
                }
            }
            line_out.push(b'\n');
        }
    }
}

/// Writes and empties `buf`. A reader that has gone away (`| head`) is an
/// output that cannot be written, as for every command (exit 74).
fn flush(out: &mut impl Write, buf: &mut Vec<u8>) -> Result<(), ShellError> {
    let r = out.write_all(buf).and_then(|()| out.flush());
    buf.clear();
    r.map_err(|e| ShellError::Output(format!("standard output: {e}")))
}

/// What a line is.
enum LineKind<'a> {
    /// A frame, from a `candump -l` line or candump's screen output.
    Frame {
        stamp: Option<(u64, u8)>,
        interface: &'a str,
        frame: CanFrame,
    },
    /// A blank, comment or `DROPCOUNT` line.
    Other,
    /// Neither a frame nor a line to skip: why.
    Bad(String),
}

/// How input lines are read: candump's (also its screen output) by
/// [`read_frame`], ASC and TRC by their parsers, which keep the header's
/// state and the last record's interface name.
enum InputParser {
    Candump,
    Asc(AscParser, Option<crate::candump::IfName>),
    Trc(TrcParser, Option<crate::candump::IfName>),
}

impl InputParser {
    fn new(format: LogFormat) -> Self {
        match format {
            // Binary logs come as candump lines (MF4, see `binary`) or as
            // records (BLF, [`decode_records`]).
            LogFormat::Candump | LogFormat::Mf4 | LogFormat::Blf => Self::Candump,
            LogFormat::Asc => Self::Asc(AscParser::new(), None),
            LogFormat::Trc => Self::Trc(TrcParser::new(), None),
        }
    }

    fn read_frame<'a>(&'a mut self, line: &'a [u8], line_no: usize) -> LineKind<'a> {
        let (record, name) = match self {
            Self::Candump => return read_frame(line, line_no),
            Self::Asc(p, name) => match p.parse_line(line, line_no) {
                Ok(AscLine::Record(r)) => (r, name),
                Ok(AscLine::Other) => return LineKind::Other,
                Err(e) => return LineKind::Bad(e.to_string()),
            },
            Self::Trc(p, name) => match p.parse_line(line, line_no) {
                Ok(TrcLine::Record(r)) => (r, name),
                Ok(TrcLine::Other) => return LineKind::Other,
                Err(e) => return LineKind::Bad(e.to_string()),
            },
        };
        let interface = name.insert(record.interface).as_str();
        LineKind::Frame {
            // Both formats' writers give microseconds.
            stamp: Some((record.t_ns, 6)),
            interface,
            frame: record.frame,
        }
    }
}

fn read_frame(line: &[u8], line_no: usize) -> LineKind<'_> {
    match parse_line(line, line_no) {
        Ok(Line::Record(r)) => {
            let digits = fraction_digits(line);
            // The name is the one in `line`: borrow it from there.
            let interface = interface_in(line).unwrap_or("");
            LineKind::Frame {
                stamp: Some((r.t_ns, digits)),
                interface,
                frame: r.frame,
            }
        }
        Ok(_) => LineKind::Other,
        Err(e) => match parse_screen_line(line) {
            Some(s) => LineKind::Frame {
                stamp: s.stamp,
                interface: s.interface,
                frame: s.frame,
            },
            None => LineKind::Bad(e.kind().map_or_else(|| e.to_string(), |k| k.to_string())),
        },
    }
}

/// Digits after the `.` of a `(sec.frac)` stamp at the start of `line`.
fn fraction_digits(line: &[u8]) -> u8 {
    let Some(open) = line.iter().position(|&b| b == b'(') else {
        return 6;
    };
    let rest = &line[open..];
    let dot = rest.iter().position(|&b| b == b'.');
    let close = rest.iter().position(|&b| b == b')');
    match (dot, close) {
        (Some(d), Some(c)) if d < c => u8::try_from((c - d - 1).min(9)).unwrap_or(9),
        _ => 6,
    }
}

/// The interface field of a `candump -l` line (after the `)`).
fn interface_in(line: &[u8]) -> Option<&str> {
    let close = line.iter().position(|&b| b == b')')?;
    let rest = &line[close + 1..];
    let start = rest.iter().position(|b| !b.is_ascii_whitespace())?;
    let len = rest[start..]
        .iter()
        .position(u8::is_ascii_whitespace)
        .unwrap_or(rest.len() - start);
    std::str::from_utf8(&rest[start..start + len]).ok()
}

fn trim_breaks(mut line: &[u8]) -> &[u8] {
    while let [b'\r' | b'\n', rest @ ..] = line {
        line = rest;
    }
    while let [rest @ .., b'\r' | b'\n'] = line {
        line = rest;
    }
    line
}
