//! `inertiad monitor [--config FILE] [--json] [IFACE | LOG | -]`: what the
//! daemon broadcasts, as it broadcasts it.
//!
//! The source is a live SocketCAN interface (the configuration's
//! `can.output_interface` by default, read with the daemon's sockets and
//! kernel filters on the `VIPE_*` IDs), a candump log (an existing file) or
//! standard input (`-`), in `candump -l`/`-L` lines or candump's screen
//! output. Every `VIPE_*` message of the configuration's output DBC is
//! decoded by its signal names ([`track`]).
//!
//! On a terminal the view is redrawn in place four times a second (on a log,
//! at the end too); otherwise, or with `--json`, one JSON object a line per
//! broadcast cycle, and on a live source once a second while the bus is
//! silent, so that a script sees the age grow. Ages are measured from the
//! wall clock on a live source (frames carry the kernel's receive time) and
//! from the log's latest frame on a log (standard input counts as live when
//! its first stamp is within a minute of the clock).

pub mod track;

use super::ShellError;
use super::daemon::bus::{CanBus, Fault, Link, Role};
use super::daemon::socketcan::SocketCanBus;
use super::load::{self, LoadedConfig};
use crate::candump::{
    BoundedLine, Line, MAX_LINE_LEN, parse_line, parse_screen_line, read_line_bounded,
};
use crate::frame::CanFrame;
use crate::logs::{LogFormat, ReadError, Reader};
use std::io::{self, BufReader, IsTerminal, Read, Write};
use std::path::PathBuf;
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use track::Tracker;

/// How `monitor` runs.
#[derive(Debug, Clone)]
pub struct MonitorOptions {
    /// JSON lines even on a terminal.
    pub json: bool,
    /// The log's format (default: a file's by its extension, standard
    /// input's candump).
    pub format: Option<LogFormat>,
    /// An interface, a log file or `-`; default `can.output_interface`.
    pub source: Option<String>,
    /// The broadcasts' SecOC key file (`[can.output_secoc]`).
    pub secoc_key: Option<PathBuf>,
    /// Their trip counter.
    pub secoc_trip: u16,
}

/// The terminal view is redrawn this often.
const REDRAW: Duration = Duration::from_millis(250);
/// On a silent live source, a JSON line this often.
const HEARTBEAT: Duration = Duration::from_secs(1);
/// A closed or vanished interface is reopened this often.
const REOPEN: Duration = Duration::from_millis(500);
/// Bad input lines reported one by one.
const BAD_LINES_SHOWN: u64 = 10;

enum Source {
    Log(PathBuf),
    Stdin,
    Interface(String),
}

impl Source {
    fn name(&self) -> String {
        match self {
            Self::Log(p) => p.display().to_string(),
            Self::Stdin => "<stdin>".into(),
            Self::Interface(i) => i.clone(),
        }
    }
}

/// What the reader thread sends.
enum Event {
    /// A frame and its time (ns since the epoch, or the log's).
    Frame(u64, CanFrame),
    /// The link's state changed (empty: fine again).
    Status(String),
    /// A line that is not a frame.
    BadLine(usize, String),
    /// The input ended.
    End,
}

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Run `monitor`.
pub fn run(loaded: &LoadedConfig, opts: &MonitorOptions) -> Result<(), ShellError> {
    let (_, output_db) = load::dbcs(loaded)?;
    let db_name = output_db.source_name().to_string();
    let mut tracker = Tracker::new(output_db);
    if tracker.ids().is_empty() {
        return Err(ShellError::Config(format!(
            "{db_name}: no {} messages to monitor",
            track::PREFIX
        )));
    }
    match (&opts.secoc_key, &loaded.config.can.output_secoc) {
        (Some(path), Some(c)) => {
            let key = load::read_secoc_key(path)
                .map_err(|e| ShellError::Config(format!("can.output_secoc.key: {e}")))?;
            tracker
                .set_secoc(c, &key, opts.secoc_trip)
                .map_err(|e| ShellError::Config(format!("can.output_secoc: {e}")))?;
        }
        (Some(_), None) => {
            return Err(ShellError::Config(format!(
                "{}: --secoc-key verifies the broadcasts of [can.output_secoc], which the \
                 configuration does not have",
                loaded.source_name()
            )));
        }
        (None, _) => {}
    }
    let source = match opts.source.as_deref() {
        None => Source::Interface(loaded.config.can.output_interface.clone()),
        Some("-") => Source::Stdin,
        // A name with a '/' or of an existing file is a file (a missing one
        // an error below, not an interface retried for ever).
        Some(s) if s.contains('/') || std::path::Path::new(s).exists() => {
            Source::Log(PathBuf::from(s))
        }
        Some(s) => Source::Interface(s.to_string()),
    };
    let name = source.name();
    let (tx, rx) = mpsc::sync_channel::<Event>(4096);
    let live = matches!(source, Source::Interface(_));
    match source {
        Source::Log(path) => {
            let file = std::fs::File::open(&path).map_err(|e| {
                let message = format!("{}: cannot open: {e}", path.display());
                if e.kind() == io::ErrorKind::NotFound {
                    ShellError::Missing(message)
                } else {
                    ShellError::Data(message)
                }
            })?;
            let format = load::log_format(&path, opts.format);
            if format == LogFormat::Mf4 {
                // MF4 follows its links by seeking.
                let reader = Reader::seekable(format, BufReader::with_capacity(1 << 16, file));
                std::thread::spawn(move || send_records(reader, &tx));
            } else {
                std::thread::spawn(move || read_log(Box::new(file), format, &tx));
            }
        }
        Source::Stdin => {
            let format = opts.format.unwrap_or(LogFormat::Candump);
            std::thread::spawn(move || read_log(Box::new(io::stdin()), format, &tx));
        }
        Source::Interface(iface) => {
            let ids = tracker.ids();
            std::thread::spawn(move || read_interface(&iface, &ids, &tx));
        }
    }
    let terminal = !opts.json && io::stdout().is_terminal();
    let mut out = io::stdout().lock();
    let mut clock = Clock::new(live, opts.source.as_deref() == Some("-"));
    let mut status = String::new();
    let mut bad_lines = 0u64;
    let mut last_draw: Option<Instant> = None;
    let mut last_line = Instant::now();
    // A reader gone away (`| head`) too: exit 74, as for every command.
    let write = |out: &mut io::StdoutLock<'_>, text: &str| -> Result<(), ShellError> {
        out.write_all(text.as_bytes())
            .and_then(|()| out.flush())
            .map_err(|e| ShellError::Output(format!("standard output: {e}")))
    };
    loop {
        let event = rx.recv_timeout(REDRAW);
        let mut ended = false;
        match event {
            Ok(Event::Frame(t_ns, frame)) => {
                clock.saw(t_ns);
                status.clear();
                if !terminal && tracker.starts_cycle(&frame, t_ns) {
                    let line = tracker.json(&name, clock.now(&tracker)) + "\n";
                    write(&mut out, &line)?;
                    tracker.start_cycle();
                    last_line = Instant::now();
                }
                tracker.frame(t_ns, &frame);
                if !terminal && tracker.cycle_complete() {
                    let line = tracker.json(&name, clock.now(&tracker)) + "\n";
                    write(&mut out, &line)?;
                    tracker.start_cycle();
                    last_line = Instant::now();
                }
            }
            Ok(Event::Status(s)) => {
                // On a terminal the header shows it.
                if !s.is_empty() && !terminal {
                    eprintln!("inertiad monitor: {name}: {s}");
                }
                status = s;
            }
            Ok(Event::BadLine(line, why)) => {
                bad_lines += 1;
                if bad_lines <= BAD_LINES_SHOWN && !terminal {
                    eprintln!("inertiad monitor: {name}:{line}: {why}");
                }
            }
            Ok(Event::End) | Err(RecvTimeoutError::Disconnected) => ended = true,
            Err(RecvTimeoutError::Timeout) => {
                // A silent live bus: what was received, then its age growing.
                if !terminal && clock.is_live() && last_line.elapsed() >= HEARTBEAT {
                    let line = tracker.json(&name, clock.now(&tracker)) + "\n";
                    write(&mut out, &line)?;
                    tracker.start_cycle();
                    last_line = Instant::now();
                }
            }
        }
        if terminal && (ended || last_draw.is_none_or(|d| d.elapsed() >= REDRAW)) {
            let mut lines = tracker.lines(&name, clock.now(&tracker), &status);
            if bad_lines > 0 {
                lines.push(format!("{bad_lines} lines of the input are not frames"));
            }
            write(&mut out, &redraw(&lines))?;
            last_draw = Some(Instant::now());
        }
        if ended {
            break;
        }
    }
    if !terminal && tracker.has_pending() {
        let line = tracker.json(&name, clock.now(&tracker)) + "\n";
        write(&mut out, &line)?;
    }
    if bad_lines > BAD_LINES_SHOWN {
        eprintln!("inertiad monitor: {name}: {bad_lines} lines are not frames");
    }
    Ok(())
}

/// The screen: home, each line cleared to its end, the rest cleared.
fn redraw(lines: &[String]) -> String {
    let mut s = String::from("\x1b[H");
    for l in lines {
        s.push_str(l);
        s.push_str("\x1b[K\n");
    }
    s.push_str("\x1b[J");
    s
}

/// What "now" is for the ages.
struct Clock {
    live: bool,
    /// Standard input: live or not is decided by its first stamp.
    decide: bool,
}

impl Clock {
    fn new(live: bool, stdin: bool) -> Self {
        Self {
            live,
            decide: stdin,
        }
    }

    fn saw(&mut self, t_ns: u64) {
        if self.decide {
            self.decide = false;
            self.live = wall_ns().abs_diff(t_ns) < 60_000_000_000;
        }
    }

    fn is_live(&self) -> bool {
        self.live
    }

    fn now(&self, tracker: &Tracker) -> Option<u64> {
        if self.live {
            Some(wall_ns())
        } else {
            tracker.latest_ns()
        }
    }
}

/// Reads a log in `format` and sends its frames: candump by its lines
/// ([`read_lines`]), ASC and TRC by their readers.
fn read_log(input: Box<dyn Read + Send>, format: LogFormat, tx: &SyncSender<Event>) {
    if format == LogFormat::Candump {
        return read_lines(input, tx);
    }
    send_records(
        Reader::new(format, BufReader::with_capacity(1 << 16, input)),
        tx,
    );
}

/// Sends the frames and bad lines of a log reader, then the end.
fn send_records(
    reader: impl Iterator<Item = Result<crate::candump::LogRecord, ReadError>>,
    tx: &SyncSender<Event>,
) {
    for item in reader {
        let event = match item {
            Ok(r) => Event::Frame(r.t_ns, r.frame),
            Err(ReadError::Io { source, .. }) => {
                let _ = tx.send(Event::Status(format!("cannot read: {source}")));
                break;
            }
            Err(ReadError::Parse { line, kind }) => Event::BadLine(line, kind.to_string()),
            // Its own words say where (a byte, an object and its container).
            Err(e @ ReadError::Blf(_)) => Event::BadLine(e.line(), e.to_string()),
        };
        if tx.send(event).is_err() {
            return;
        }
    }
    let _ = tx.send(Event::End);
}

/// Reads candump lines (`-l`/`-L`, or the screen output, stamped with the
/// time of reading when it has no stamp) and sends their frames.
fn read_lines(input: Box<dyn Read + Send>, tx: &SyncSender<Event>) {
    let mut reader = BufReader::with_capacity(1 << 16, input);
    let mut buf = Vec::with_capacity(256);
    let mut line_no = 0usize;
    loop {
        match read_line_bounded(&mut reader, &mut buf, MAX_LINE_LEN) {
            Ok(BoundedLine::End) => break,
            Ok(BoundedLine::Line) => {}
            Ok(BoundedLine::TooLong) => {
                line_no += 1;
                let why = format!("longer than {MAX_LINE_LEN} bytes, skipped");
                if tx.send(Event::BadLine(line_no, why)).is_err() {
                    return;
                }
                continue;
            }
            Err(e) => {
                let _ = tx.send(Event::Status(format!("cannot read: {e}")));
                break;
            }
        }
        line_no += 1;
        let event = match parse_line(&buf, line_no) {
            Ok(Line::Record(r)) => Event::Frame(r.t_ns, r.frame),
            Ok(_) => continue,
            Err(e) => match parse_screen_line(buf.trim_ascii()) {
                Some(s) => Event::Frame(s.stamp.map_or_else(wall_ns, |(t, _)| t), s.frame),
                None => Event::BadLine(
                    line_no,
                    e.kind().map_or_else(|| e.to_string(), |k| k.to_string()),
                ),
            },
        };
        if tx.send(event).is_err() {
            return;
        }
    }
    let _ = tx.send(Event::End);
}

/// Reads the interface with the daemon's sockets: kernel filters on `ids`,
/// kernel receive stamps; a link that goes down is waited for, one that
/// vanishes is reopened by name.
fn read_interface(iface: &str, ids: &[(u32, bool)], tx: &SyncSender<Event>) {
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            let _ = tx.send(Event::Status(format!("cannot start: {e}")));
            let _ = tx.send(Event::End);
            return;
        }
    };
    runtime.block_on(async {
        let mut bus = SocketCanBus::new();
        let link = Link::Input(0);
        let mut open = false;
        loop {
            if !open {
                match bus.open(link, iface, Role::Input { ids }) {
                    Ok(()) => {
                        open = true;
                        if tx.send(Event::Status(String::new())).is_err() {
                            return;
                        }
                    }
                    Err(e) => {
                        if tx
                            .send(Event::Status(format!("cannot open {iface}: {e}; retrying")))
                            .is_err()
                        {
                            return;
                        }
                        tokio::time::sleep(REOPEN).await;
                        continue;
                    }
                }
            }
            let (_, item) = bus.recv().await;
            let event = match item {
                Ok(r) => Event::Frame(r.t_ns.unwrap_or_else(wall_ns), r.frame),
                Err(e) => match Fault::of(&e) {
                    // The socket stays bound; frames resume when the link is up.
                    Fault::Down => Event::Status(format!("{iface} is down")),
                    Fault::Gone => {
                        bus.close(link);
                        open = false;
                        Event::Status(format!("{iface} is gone; reopening"))
                    }
                    _ => Event::Status(format!("{iface}: {e}")),
                },
            };
            if tx.send(event).is_err() {
                return;
            }
        }
    });
}
