//! `inertiad replay`: the core over a candump log, as fast as the CPU allows.
//!
//! Frames go through the same [`Gateway`] as the live daemon, so the broadcast
//! frames written here are the frames the daemon would send, stamped on the
//! input's time base. Bad lines and undecodable frames are counted and
//! reported, never fatal; the output log is written to a temporary file and
//! renamed only when complete.

use super::ShellError;
use super::atomic::{self, OutputFile};
use super::load::{self, LoadedConfig};
use super::parquet;
use super::plot;
use super::static_cmd;
use crate::candump::IfName;
use crate::estimator::estimate::Estimate;
use crate::gateway::{Counters, Gateway, Output};
use crate::logs::{FrameSource, LogFormat, ReadError, Reader, Writer};
use crate::sim::truth::Truth;
use crate::validation::Errors;
use std::io::{self, BufRead, BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};

/// What `replay` was asked to do.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The log to read (`-` for standard input).
    pub input: PathBuf,
    /// Its format (default: by its extension, see [`load::log_format`]).
    pub format: Option<LogFormat>,
    /// Where to write the broadcast frames as a log.
    pub output: Option<PathBuf>,
    /// The written log's format (default: by its extension).
    pub output_format: Option<LogFormat>,
    /// Interface name for the written frames (default: `can.output_interface`).
    pub interface: Option<String>,
    /// One JSON object per estimate on standard output.
    pub json: bool,
    /// Draw the estimates over time into this SVG file.
    pub plot: Option<PathBuf>,
    /// True values (the `simulate` truth JSON) for the plot and the summary.
    pub truth: Option<PathBuf>,
    /// No progress bar.
    pub quiet: bool,
    /// Write one row per update into this Parquet file (docs/fleet.md).
    pub parquet: Option<PathBuf>,
    /// The secured inputs' SecOC key (`--secoc-key FILE`); without it
    /// their frames are not used.
    pub secoc_key: Option<PathBuf>,
    /// The trip counter the log's senders used (`--secoc-trip`).
    pub secoc_trip: u16,
}

/// What a replay saw.
#[derive(Debug, Clone, Default)]
pub struct ReplaySummary {
    /// Log lines read.
    pub lines: u64,
    /// Frames handed to the gateway.
    pub records: u64,
    /// Lines that could not be parsed.
    pub bad_lines: u64,
    /// The first bad line's message.
    pub first_bad_line: Option<String>,
    /// Gateway counters.
    pub counters: Counters,
    /// The last estimate.
    pub last: Option<Estimate>,
    /// Time of the first record, s on the input's time base.
    pub first_t_s: Option<f64>,
    /// Stamps of the first record and the latest one, ns (the span a log
    /// covers; frames stamped before the latest are dropped by the gateway).
    pub stamps_ns: Option<(u64, u64)>,
}

/// Run a replay with the CLI's options.
pub fn run(loaded: &LoadedConfig, opts: &ReplayOptions) -> Result<(), ShellError> {
    let truth = opts.truth.as_deref().map(read_truth).transpose()?;
    let (input_db, output_db) = load::dbcs(loaded)?;
    let config = &loaded.config;
    let mut gateway = load::gateway(config, &loaded.source_name(), input_db, output_db)?;
    if let Some(path) = &opts.secoc_key {
        let mut keys = load::secoc_keys(config, load::SecOcKeySource::File(path))?;
        keys.trip = opts.secoc_trip;
        gateway
            .set_secoc_keys(&keys)
            .map_err(|e| ShellError::Config(format!("{}: {e}", loaded.source_name())))?;
    }
    let interface = opts
        .interface
        .clone()
        .unwrap_or_else(|| config.can.output_interface.clone());
    // The names check-config takes for can.output_interface, no others.
    let interface = IfName::new(&interface)
        .map_err(|e| e.to_string())
        .and_then(|name| {
            let linux = interface.len() <= 15
                && !interface.contains(['/', ':'])
                && interface != "."
                && interface != "..";
            if linux {
                Ok(name)
            } else {
                Err("not a Linux interface name (1 to 15 bytes, no '/' or ':', not . or ..)".into())
            }
        })
        .map_err(|e| ShellError::Data(format!("--interface {interface}: {e}")))?;

    // Every output opened (and checked against the inputs and each other)
    // before anything is read: nothing is replaced unless all of them can be
    // written, and none of them is replaced until the replay succeeded.
    let mut requests: Vec<(&str, &Path)> = Vec::new();
    if let Some(o) = &opts.output {
        requests.push(("-o", o));
    }
    if opts.json {
        requests.push(("--json", Path::new("-")));
    }
    if let Some(p) = &opts.plot {
        requests.push(("--plot", p));
    }
    if let Some(p) = &opts.parquet {
        requests.push(("--parquet", p));
    }
    let config_inputs = load::config_inputs(loaded);
    let mut inputs: Vec<(&str, &Path)> = vec![("", &opts.input)];
    if let Some(t) = &opts.truth {
        inputs.push(("--truth", t));
    }
    inputs.extend(config_inputs.iter().map(|(k, p)| (*k, p.as_path())));
    let mut outputs = atomic::plan(&requests, &inputs)?.into_iter();
    let output = opts.output.as_ref().and_then(|_| outputs.next());
    let json_output = opts.json.then(|| outputs.next()).flatten();
    let plot_output = opts.plot.as_ref().and_then(|_| outputs.next());
    let parquet_output = opts.parquet.as_ref().and_then(|_| outputs.next());

    let input = load::log_input(&opts.input, opts.format)?;
    let size = input.size;
    let mut json_out = json_output
        .as_ref()
        .map(|o| BufWriter::with_capacity(1 << 16, o.writer()));
    let progress = progress_bar(size, opts.quiet);
    // Thinned as they come: a plot of a long log takes bounded memory.
    let mut estimates = plot::Kept::default();
    let keep_series = opts.plot.is_some();

    let output_format = opts
        .output
        .as_deref()
        .map(|p| load::log_format(p, opts.output_format));
    let log_name = opts.input.display().to_string();
    let mut table = parquet_output
        .as_ref()
        .map(|o| {
            parquet::Rows::new(
                BufWriter::with_capacity(1 << 16, o.writer()),
                &log_name,
                gateway.estimator().model().point_names().clone(),
            )
            .map_err(|e| o.write_error(&e))
        })
        .transpose()?;
    let writer = output
        .as_ref()
        .zip(output_format)
        .map(|(o, format)| Writer::new(format, BufWriter::with_capacity(1 << 16, o.writer())));
    // A write error, named by the output it came from.
    let mut sink_error: Option<ShellError> = None;
    let (format, head) = (input.format, input.head);
    // The -o log is formatted and written in a thread of its own (its
    // outcome: the writer back, or the first write error).
    let (result, log) = std::thread::scope(|scope| {
        let mut log = match writer
            .map(|w| LogThread::spawn(scope, w, &interface))
            .transpose()
        {
            Ok(log) => log,
            Err(e) => return (Err(e), None),
        };
        let result = replay_from(gateway, input.reader, &opts.input, |event| {
            match event {
                Event::Frame(t_ns, frame) => {
                    if let (Some(l), Some(o)) = (log.as_mut(), output.as_ref()) {
                        l.push(t_ns, frame)
                            .map_err(|e| record(&mut sink_error, o, e))?;
                    }
                }
                Event::Estimate(e) => {
                    if let (Some(out), Some(o)) = (json_out.as_mut(), json_output.as_ref()) {
                        serde_json::to_writer(&mut *out, &e)
                            .map_err(io::Error::other)
                            .and_then(|()| out.write_all(b"\n"))
                            .map_err(|e| record(&mut sink_error, o, e))?;
                    }
                    if let (Some(t), Some(o)) = (table.as_mut(), parquet_output.as_ref()) {
                        t.push(&e).map_err(|e| record(&mut sink_error, o, e))?;
                    }
                    if keep_series {
                        estimates.push(e);
                    }
                }
                Event::Progress(bytes) => {
                    if let Some(p) = &progress {
                        p.set_position(bytes);
                    }
                }
            }
            Ok(())
        });
        (result, log.map(LogThread::finish))
    });
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    let summary = result.map_err(|e| sink_error.take().unwrap_or(e))?;
    if summary.records == 0 && summary.bad_lines > 0 {
        return Err(load::unreadable_log(
            &opts.input,
            format,
            &head,
            summary.bad_lines,
            summary.first_bad_line.as_deref().unwrap_or_default(),
        ));
    }
    if let (Some(out), Some(o)) = (json_out.as_mut(), json_output.as_ref()) {
        out.flush().map_err(|e| o.write_error(&e))?;
    }
    if let (Some(w), Some(o)) = (log, output.as_ref()) {
        w.and_then(Writer::finish_seekable)
            .map_err(|e| o.write_error(&e))?;
    }
    if let (Some(t), Some(o)) = (table.take(), parquet_output.as_ref()) {
        t.finish()
            .and_then(|mut w| w.flush())
            .map_err(|e| o.write_error(&e))?;
    }
    drop((json_out, table));
    if let (Some(path), Some(o)) = (&opts.plot, plot_output.as_ref()) {
        let truth = truth
            .as_ref()
            .map(serde_json::to_value)
            .transpose()
            .map_err(|e| ShellError::Internal(e.to_string()))?;
        let name = opts.input.file_name().map_or_else(
            || opts.input.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let title = format!("inertiad replay of {name} ({})", loaded.source_name());
        plot::estimates_svg(path, o, estimates.as_slice(), truth.as_ref(), &title)?;
    }
    // Only now, with every output complete, is anything replaced.
    let stdout_taken = [&output, &json_output, &plot_output, &parquet_output]
        .iter()
        .any(|o| o.as_ref().is_some_and(OutputFile::is_stdout));
    atomic::commit_all(
        [output, json_output, plot_output, parquet_output]
            .into_iter()
            .flatten()
            .collect(),
    )?;
    report(&summary, opts, loaded, truth.as_ref(), stdout_taken)
}

/// Frames handed to the log-writing thread in one batch.
const WRITE_BATCH: usize = 1024;

type Frames = Vec<(u64, crate::frame::CanFrame)>;

/// The thread that formats and writes the `-o` log: frames reach it in
/// batches, in their order, so the log is the same bytes as written in
/// line. Its first write error ends it; the next batch handed over then
/// gets that error back.
struct LogThread<'scope, W: Write + Send> {
    batch: Frames,
    send: Option<std::sync::mpsc::SyncSender<Frames>>,
    recycled: std::sync::mpsc::Receiver<Frames>,
    thread: Option<std::thread::ScopedJoinHandle<'scope, io::Result<Writer<W>>>>,
}

impl<'scope, W: Write + Send + 'scope> LogThread<'scope, W> {
    fn spawn<'env>(
        scope: &'scope std::thread::Scope<'scope, 'env>,
        mut writer: Writer<W>,
        interface: &'scope IfName,
    ) -> Result<Self, ShellError> {
        let (send, batches) = std::sync::mpsc::sync_channel::<Frames>(BATCHES_AHEAD);
        let (recycle, recycled) = std::sync::mpsc::channel::<Frames>();
        let thread = std::thread::Builder::new()
            .name("replay-writer".into())
            .spawn_scoped(scope, move || {
                for mut batch in batches {
                    for (t_ns, frame) in batch.drain(..) {
                        writer.write_frame(t_ns, interface, &frame)?;
                    }
                    let _ = recycle.send(batch);
                }
                tracing::debug!(
                    writer_cpu_s = thread_cpu_s().unwrap_or(f64::NAN),
                    "replay writing thread's CPU time"
                );
                Ok(writer)
            })
            .map_err(|e| ShellError::Internal(format!("cannot start the writing thread: {e}")))?;
        Ok(Self {
            batch: Vec::with_capacity(WRITE_BATCH),
            send: Some(send),
            recycled,
            thread: Some(thread),
        })
    }

    /// Queue one frame; a full batch goes to the thread.
    fn push(&mut self, t_ns: u64, frame: crate::frame::CanFrame) -> io::Result<()> {
        self.batch.push((t_ns, frame));
        if self.batch.len() < WRITE_BATCH {
            return Ok(());
        }
        let next = self
            .recycled
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(WRITE_BATCH));
        let full = std::mem::replace(&mut self.batch, next);
        match self.send.as_ref().map(|s| s.send(full)) {
            Some(Ok(())) => Ok(()),
            // The thread ended: its error is the answer.
            _ => Err(self
                .join()
                .err()
                .unwrap_or_else(|| io::Error::other("the log's writing thread ended early"))),
        }
    }

    /// The last batch written, the thread ended: the writer (not yet
    /// finished), or the first write error.
    fn finish(mut self) -> io::Result<Writer<W>> {
        let last = std::mem::take(&mut self.batch);
        if let Some(s) = &self.send
            && !last.is_empty()
        {
            // A send that fails finds the thread ended: join says why.
            let _ = s.send(last);
        }
        self.join()
    }

    fn join(&mut self) -> io::Result<Writer<W>> {
        self.send = None;
        match self.thread.take().map(std::thread::ScopedJoinHandle::join) {
            Some(Ok(outcome)) => outcome,
            Some(Err(_)) => Err(io::Error::other("the log's writing thread panicked")),
            None => Err(io::Error::other("the log's writing thread ended early")),
        }
    }
}

/// Keep the first write error, named by its output, for the message.
fn record(slot: &mut Option<ShellError>, output: &OutputFile, e: io::Error) -> io::Error {
    slot.get_or_insert_with(|| output.write_error(&e));
    e
}

/// What the replay loop hands its sink.
#[expect(
    clippy::large_enum_variant,
    reason = "one estimate an update through a short queue: boxing it would allocate at every update"
)]
pub enum Event {
    /// A broadcast frame and its stamp.
    Frame(u64, crate::frame::CanFrame),
    /// A published estimate.
    Estimate(Estimate),
    /// Bytes of input consumed so far (roughly).
    Progress(u64),
}

/// The replay loop over a candump log: every record through the gateway,
/// every output to `sink`. Public for benchmarks and tests.
#[cfg_attr(
    not(feature = "internals"),
    expect(dead_code, reason = "the benchmarks' and tests' entry point")
)]
pub fn replay_into(
    gateway: Gateway,
    reader: impl BufRead + Send,
    source: &Path,
    sink: impl FnMut(Event) -> io::Result<()>,
) -> Result<ReplaySummary, ShellError> {
    replay_from(
        gateway,
        Reader::new(LogFormat::Candump, reader),
        source,
        sink,
    )
}

/// Records read ahead in one batch: enough that the hand-over between the
/// threads costs next to nothing per record, few enough to stay in cache.
const BATCH: usize = 1024;
/// Batches in flight between the reading thread and the estimator's.
const BATCHES_AHEAD: usize = 4;

type Item = Result<crate::logs::LogRecord, ReadError>;

/// A record and, for a frame, the gateway decoder's decoding of it.
type Decodable = (Item, Option<crate::gateway::mapping::Decoded>);

/// The replay loop over a log of any format (see [`replay_into`]).
///
/// The log is read and parsed in a thread of its own, in batches, while this
/// thread runs the gateway: the records reach the gateway in the same order
/// as from a single thread, so every output is the same, byte for byte. (A
/// write error ends the loop at once; the reading thread then stops at its
/// next batch, so a replay of standard input that failed waits for that
/// batch, or the input's end, before it exits.)
pub fn replay_from<S: FrameSource + Send>(
    gateway: Gateway,
    reader: S,
    source: &Path,
    sink: impl FnMut(Event) -> io::Result<()>,
) -> Result<ReplaySummary, ShellError> {
    std::thread::scope(|scope| {
        let (batches, received) = std::sync::mpsc::sync_channel::<Vec<Decodable>>(BATCHES_AHEAD);
        // Emptied batches come back to be filled again: no allocation per
        // batch once the first few are made.
        let (recycle, recycled) = std::sync::mpsc::channel::<Vec<Decodable>>();
        // The frames are decoded here too (pure work, so the same readings
        // as the gateway's own decode): the gateway's thread is the longer.
        let mut decoder = gateway.decoder();
        let reading = std::thread::Builder::new()
            .name("replay-reader".into())
            .spawn_scoped(scope, move || {
                let mut reader = reader;
                loop {
                    let mut batch = recycled
                        .try_recv()
                        .unwrap_or_else(|_| Vec::with_capacity(BATCH));
                    batch.extend(reader.by_ref().take(BATCH).map(|item| {
                        let decoded = item.as_ref().ok().map(|r| decoder.decode(&r.frame));
                        (item, decoded)
                    }));
                    let more = batch.len() == BATCH;
                    if batch.is_empty() || batches.send(batch).is_err() || !more {
                        break;
                    }
                }
                (reader.stats(), thread_cpu_s())
            })
            .map_err(|e| ShellError::Internal(format!("cannot start the reading thread: {e}")))?;
        let result = run_gateway(gateway, source, sink, |handle| {
            for mut batch in received {
                // By reference: a record and its decoding are not moved
                // again on their way to the gateway.
                for (item, decoded) in &batch {
                    handle(item, decoded.as_ref())?;
                }
                batch.clear();
                let _ = recycle.send(batch);
            }
            Ok(())
        });
        // Whatever the outcome, the reading thread ends: its next send fails.
        let (stats, reader_cpu_s) = reading
            .join()
            .map_err(|_| ShellError::Internal("the reading thread panicked".into()))?;
        // Each thread's CPU time, for tools/bench_replay.py: on idle cores
        // the replay takes as long as the longer of the two.
        tracing::debug!(
            reader_cpu_s = reader_cpu_s.unwrap_or(f64::NAN),
            gateway_cpu_s = thread_cpu_s().unwrap_or(f64::NAN),
            "replay threads' CPU time"
        );
        result.map(|mut summary| {
            summary.lines = stats.lines;
            summary
        })
    })
}

/// The calling thread's CPU time so far, s (Linux's scheduler statistics:
/// nanoseconds on the CPU, the first field), where the kernel says it.
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

/// The gateway over the records, in their order: `feed` hands each to the
/// function it is given.
fn run_gateway(
    mut gateway: Gateway,
    source: &Path,
    mut sink: impl FnMut(Event) -> io::Result<()>,
    feed: impl FnOnce(
        &mut dyn FnMut(&Item, Option<&crate::gateway::mapping::Decoded>) -> Result<(), ShellError>,
    ) -> Result<(), ShellError>,
) -> Result<ReplaySummary, ShellError> {
    let mut summary = ReplaySummary::default();
    let io_err = |e: io::Error| ShellError::Output(format!("writing output: {e}"));
    let mut bytes_approx = 0u64;
    feed(&mut |item, decoded| {
        match item {
            Ok(record) => {
                summary.records += 1;
                summary.first_t_s.get_or_insert(record.t_ns as f64 * 1e-9);
                let (_, latest) = summary.stamps_ns.get_or_insert((record.t_ns, record.t_ns));
                *latest = record.t_ns.max(*latest);
                bytes_approx += 32 + 2 * record.frame.len() as u64;
                gateway.handle_frame_decoded(record.t_ns, &record.frame, decoded);
                while let Some(out) = gateway.poll_output() {
                    match out {
                        Output::Frame(f) => sink(Event::Frame(f.t_ns, f.value)),
                        Output::Estimate(e) => {
                            summary.last = Some(e.clone());
                            sink(Event::Estimate(e))
                        }
                    }
                    .map_err(io_err)?;
                }
                if summary.records % 65_536 == 0 {
                    sink(Event::Progress(bytes_approx)).map_err(io_err)?;
                }
            }
            Err(ReadError::Io { line, source: e }) => {
                return Err(ShellError::Data(format!(
                    "{}:{line}: cannot read: {e}",
                    source.display()
                )));
            }
            Err(e) => {
                summary.bad_lines += 1;
                if summary.first_bad_line.is_none() {
                    summary.first_bad_line = Some(format!("{}:{e}", source.display()));
                }
                if summary.bad_lines <= 10 {
                    tracing::warn!(file = %source.display(), error = %e, "bad log line");
                }
            }
        }
        Ok(())
    })?;
    summary.counters = gateway.counters();
    Ok(summary)
}

fn progress_bar(size: Option<u64>, quiet: bool) -> Option<indicatif::ProgressBar> {
    if quiet || !io::stderr().is_terminal() {
        return None;
    }
    let size = size?;
    if size < 4 << 20 {
        return None;
    }
    let bar = indicatif::ProgressBar::new(size);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} replaying {bar:40} {bytes}/{total_bytes} ({eta})",
    ) {
        bar.set_style(style);
    }
    Some(bar)
}

/// The counters on standard error; the final estimate on standard output,
/// or on standard error when standard output is one of the outputs.
fn report(
    s: &ReplaySummary,
    opts: &ReplayOptions,
    loaded: &LoadedConfig,
    truth: Option<&Truth>,
    stdout_taken: bool,
) -> Result<(), ShellError> {
    let c = &s.counters;
    let mut err = io::stderr().lock();
    let _ = writeln!(
        err,
        "replay: {} frames from {}, {} bad lines, {} unknown IDs, {} wrong lengths, {} error frames, {} frozen counters, {} frames sent",
        s.records,
        opts.input.display(),
        s.bad_lines,
        c.unknown_id,
        c.wrong_length,
        c.error_frames,
        c.counter_frozen,
        c.transmitted
    );
    if let Some(first) = &s.first_bad_line {
        let _ = writeln!(err, "replay: first bad line: {first}");
    }
    let e2e_failed = c.e2e_crc + c.e2e_repeated + c.e2e_wrong_sequence + c.e2e_not_valid;
    if e2e_failed + c.e2e_timeout > 0 {
        let _ = writeln!(
            err,
            "replay: E2E: {e2e_failed} input frames not used ({} wrong CRC or length, {} repeated, {} wrong sequence, {} while their state machine was not VALID), {} timeouts, {} times INVALID",
            c.e2e_crc,
            c.e2e_repeated,
            c.e2e_wrong_sequence,
            c.e2e_not_valid,
            c.e2e_timeout,
            c.e2e_invalid
        );
    }
    if c.secoc_failed() > 0 {
        let _ = writeln!(
            err,
            "replay: SecOC: {} secured input frames failed verification and were not used ({} wrong authenticator, {} freshness outside the window, {} replayed, {} too short, {} without a key: --secoc-key FILE)",
            c.secoc_failed(),
            c.secoc_mac,
            c.secoc_freshness,
            c.secoc_replayed,
            c.secoc_length,
            c.secoc_no_key
        );
    }
    if c.secoc_sync_failed + c.secoc_sync_stale > 0 {
        let _ = writeln!(
            err,
            "replay: SecOC: {} synchronisation messages verified, {} refused ({} wrong authenticator or length, {} with older counters)",
            c.secoc_sync,
            c.secoc_sync_failed + c.secoc_sync_stale,
            c.secoc_sync_failed,
            c.secoc_sync_stale
        );
    }
    if c.stamp_backwards > 0 {
        let _ = writeln!(
            err,
            "replay: warning: {} frames stamped before the latest frame read before them were dropped (the log is not in time order)",
            c.stamp_backwards
        );
    }
    if c.updates_skipped > 0 {
        let _ = writeln!(
            err,
            "replay: warning: {} update slots skipped over forward jumps of the stamps (clock steps of more than {} updates)",
            c.updates_skipped,
            crate::gateway::MAX_CATCH_UP_UPDATES
        );
    }
    drop(err);
    if opts.json {
        return Ok(());
    }
    let text = summary_text(s, opts, loaded, truth);
    if stdout_taken {
        let _ = io::stderr().write_all(text.as_bytes());
        return Ok(());
    }
    super::print_stdout(&text)
}

fn summary_text(
    s: &ReplaySummary,
    opts: &ReplayOptions,
    loaded: &LoadedConfig,
    truth: Option<&Truth>,
) -> String {
    let c = &s.counters;
    let Some(last) = &s.last else {
        return match s.stamps_ns {
            _ if c.decoded == 0 && c.stamp_backwards == 0 => {
                "no estimate: the log holds no input frames the configuration knows\n".into()
            }
            Some((first, latest)) => format!(
                "no estimate: the log's stamps span {:.6} s from its first frame to its latest{}, less than the update period ({} s): no update instant is reached\n",
                (latest - first) as f64 * 1e-9,
                if c.stamp_backwards > 0 {
                    format!(
                        " ({} frames stamped before an earlier one were dropped)",
                        c.stamp_backwards
                    )
                } else {
                    String::new()
                },
                loaded.config.estimator.update_period_s
            ),
            None => "no estimate: the log holds no frames\n".into(),
        };
    };
    let first_t = s.first_t_s.unwrap_or(0.0);
    let title = format!(
        "final estimate, {:.1} s into {} ({})",
        last.t_s.unwrap_or(first_t) - first_t,
        opts.input.display(),
        loaded.source_name()
    );
    let mut text = static_cmd::table(last, &title);
    if let Some(t) = truth {
        // The truth in force at the last estimate, on the log's time base
        // when the truth says what it is, else the drive's final load.
        let values = match (t.t0_s, last.t_s) {
            (Some(t0), Some(t_s)) => t.at(t_s - t0),
            _ => &t.values,
        };
        let errors = Errors::of(last, values, &loaded.config.vehicle);
        text.push_str(&static_cmd::truth_table(last, values, &errors));
    }
    text
}

/// Read a truth JSON (the `simulate` output).
pub fn read_truth(path: &Path) -> Result<Truth, ShellError> {
    let text = load::read_text(path, load::MAX_TRUTH_BYTES).map_err(|e| {
        let message = format!("--truth {}: {e}", path.display());
        if e.is_missing() {
            ShellError::Missing(message)
        } else {
            ShellError::Data(message)
        }
    })?;
    serde_json::from_str(&text).map_err(|e| {
        ShellError::Data(format!(
            "{}:{}:{}: {e}",
            path.display(),
            e.line(),
            e.column()
        ))
    })
}
