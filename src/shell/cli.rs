//! The command line (docs/design.md section 5), clap-style.

use super::{
    ShellError, calibrate, calibrate_roll, check_config, daemon, decode, load, monitor, replay,
    report, simulate, static_cmd,
};
use crate::logs::LogFormat;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// `--format`: one of the log formats, by name.
fn log_format_parser() -> impl TypedValueParser<Value = LogFormat> {
    PossibleValuesParser::new(LogFormat::ALL.map(LogFormat::name))
        .map(|name| name.parse().unwrap_or(LogFormat::Candump))
}

/// Online estimation of a vehicle's mass, centre of gravity and inertia from
/// suspension displacements on CAN.
#[derive(Debug, Parser)]
#[command(name = "inertiad", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The live daemon: read the inputs from SocketCAN, broadcast the
    /// `VIPE_*` frames every update period, until SIGTERM (SIGHUP reloads
    /// the configuration).
    Run {
        /// Configuration file.
        #[arg(long, value_name = "FILE", default_value = load::DEFAULT_CONFIG_PATH)]
        config: PathBuf,
        /// The UDS SecurityAccess secret (32 hex digits), instead of the
        /// systemd credential `$CREDENTIALS_DIRECTORY/<diagnostics.key_credential>`.
        #[arg(long, value_name = "FILE")]
        uds_key: Option<PathBuf>,
    },
    /// Load a configuration as `run` does (the file, its DBCs, every signal
    /// role and unit, the gateway) and exit: 0 when `run` would accept it,
    /// else 78 with one line naming file, key or line, and reason.
    CheckConfig {
        /// Configuration file (default: /etc/inertiad/inertiad.toml if present,
        /// else the built-in reference vehicle).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Read the DBC files from this folder, by the file names of
        /// can.input_dbc and can.output_dbc (to check a configuration before
        /// it and its DBCs are installed where it names them).
        #[arg(long, value_name = "DIR")]
        dbc_dir: Option<PathBuf>,
        /// The SecOC key file of the secured inputs (default: the systemd
        /// credential `$CREDENTIALS_DIRECTORY/<can.<role>.secoc.key>`): a
        /// secured input without its key fails the check.
        #[arg(long, value_name = "FILE")]
        secoc_key: Option<PathBuf>,
    },
    /// The steady-state estimate from four suspension displacements, as on a
    /// K&C rig.
    Static {
        /// Configuration file (default as for check-config).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Compression from the design position, mm, positive in bump:
        /// front left, front right, rear left, rear right.
        #[arg(long, num_args = 4, value_names = ["FL", "FR", "RL", "RR"], allow_negative_numbers = true, required = true)]
        disp: Vec<f64>,
        /// Specific force, m/s²: longitudinal (forward), lateral (left),
        /// vertical (up). Default: level and at rest.
        #[arg(long, num_args = 3, value_names = ["LONG", "LAT", "VERT"], allow_negative_numbers = true)]
        accel: Option<Vec<f64>>,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Fit the zero offsets of the four ride-height sensors from a candump
    /// log of the empty vehicle standing on level ground with the doors
    /// shut (at least 10 s), weighed on a scale (and on corner scales).
    /// Prints each offset (mm to add to the sensor's compression reading)
    /// with its 1-sigma; with -o, writes the configuration with the offsets
    /// in can.suspension.offset_m and the weighed mass (with corner loads,
    /// also the empty COG in the plane) in vehicle.empty, comments and
    /// layout kept. Without corner loads the diagonal (warp) offset is not
    /// observable and is kept as configured.
    Calibrate {
        /// Configuration file (default as for check-config).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Curb mass of the empty vehicle from a scale, kg.
        #[arg(long, value_name = "KG", required = true, allow_negative_numbers = true, value_parser = positive_kg)]
        mass: f64,
        /// Wheel loads from corner scales, kg: front left, front right,
        /// rear left, rear right.
        #[arg(long, num_args = 4, value_names = ["FL", "FR", "RL", "RR"], allow_negative_numbers = true, value_parser = positive_kg)]
        corner_loads_kg: Option<Vec<f64>>,
        /// Print one JSON object instead of the text report.
        #[arg(long)]
        json: bool,
        /// Write the calibrated configuration here (`-`: standard output,
        /// the report then goes to standard error); never over the input.
        #[arg(long, short, value_name = "NEW.toml")]
        output: Option<PathBuf>,
        /// The log's format: candump, asc or blf (Vector), trc (PEAK) or mf4 (ASAM
        /// MDF4) (default: by its extension, .asc, .blf, .trc or .mf4; anything
        /// else candump).
        #[arg(long, value_name = "FORMAT", value_parser = log_format_parser())]
        format: Option<LogFormat>,
        /// The standing log (candump, ASC, BLF, TRC or MF4; `-`: standard input).
        #[arg(value_name = "LOG")]
        log: PathBuf,
    },
    /// The empty roll gain of `[suspension.kinematics]` from a log of a
    /// calibration drive (the car with only a driver, through a few
    /// ordinary corners; docs/design.md 3.9).
    CalibrateRoll {
        /// Configuration file (default as for check-config).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Print one JSON object instead of the text report.
        #[arg(long)]
        json: bool,
        /// The log's format: candump, asc or blf (Vector), trc (PEAK) or mf4 (ASAM
        /// MDF4) (default: by its extension, .asc, .blf, .trc or .mf4; anything
        /// else candump).
        #[arg(long, value_name = "FORMAT", value_parser = log_format_parser())]
        format: Option<LogFormat>,
        /// The calibration drive's log (`-`: standard input).
        #[arg(value_name = "LOG")]
        log: PathBuf,
    },
    /// Run the estimator over a log (candump, Vector ASC or BLF, PEAK TRC or ASAM MDF4) as fast
    /// as the CPU allows: the broadcast frames as a log on the input's time
    /// base, estimates as JSON lines.
    Replay {
        /// Configuration file (default as for check-config).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Write the `VIPE_*` frames to this log (candump; .asc ASC; .blf BLF; .trc TRC; .mf4 MF4).
        #[arg(long, short, value_name = "OUT.log")]
        output: Option<PathBuf>,
        /// The written log's format: candump, asc, blf, trc or mf4 (default: by the
        /// extension of -o).
        #[arg(long, value_name = "FORMAT", value_parser = log_format_parser())]
        output_format: Option<LogFormat>,
        /// Interface name in the written log (default: can.output_interface).
        #[arg(long, value_name = "NAME")]
        interface: Option<String>,
        /// One JSON object per estimate on standard output.
        #[arg(long)]
        json: bool,
        /// Draw the estimates over time into an SVG file.
        #[arg(long, value_name = "FILE.svg")]
        plot: Option<PathBuf>,
        /// The true values (a `simulate` truth JSON), for the plot and summary.
        #[arg(long, value_name = "TRUTH.json")]
        truth: Option<PathBuf>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
        /// Write one row per update (every output, sigma, seat and state, and
        /// the log's name) into a Parquet file (docs/fleet.md).
        #[arg(long, value_name = "FILE.parquet")]
        parquet: Option<PathBuf>,
        /// The log's format: candump, asc or blf (Vector), trc (PEAK) or mf4 (ASAM
        /// MDF4) (default: by its extension, .asc, .blf, .trc or .mf4; anything
        /// else candump).
        #[arg(long, value_name = "FORMAT", value_parser = log_format_parser())]
        format: Option<LogFormat>,
        /// The SecOC key of the secured inputs (16 bytes, or 32 hex digits):
        /// without it their frames are not used.
        #[arg(long, value_name = "FILE")]
        secoc_key: Option<PathBuf>,
        /// The trip counter the log's senders used (the daemon's first start
        /// is trip 1).
        #[arg(long, value_name = "N", default_value_t = 1)]
        secoc_trip: u16,
        /// The log: candump, ASC, BLF, TRC or MF4 (`-` for standard input).
        #[arg(value_name = "IN.log")]
        input: PathBuf,
    },
    /// Simulate a drive of a known loaded vehicle: a candump log of its
    /// sensors, and its true parameters.
    Simulate {
        /// Configuration file (default as for check-config).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// The scenario (see tests/scenarios/README.md).
        #[arg(long, value_name = "FILE")]
        scenario: PathBuf,
        /// The log to write (candump; .asc ASC; .blf BLF; .trc TRC; .mf4 MF4).
        #[arg(long, short, value_name = "OUT.log")]
        output: PathBuf,
        /// The written log's format: candump, asc, blf, trc or mf4 (default: by the
        /// extension of -o).
        #[arg(long, value_name = "FORMAT", value_parser = log_format_parser())]
        format: Option<LogFormat>,
        /// Write the true parameters here as JSON.
        #[arg(long, value_name = "TRUTH.json")]
        truth: Option<PathBuf>,
        /// Unix time of the log's first frame, s.
        #[arg(long, value_name = "SECONDS", default_value_t = simulate::DEFAULT_START_EPOCH_S)]
        start_epoch: u64,
    },
    /// Run the validation scenarios and print the accuracy table beside the
    /// paper's Table 4 (Markdown).
    Report {
        /// Configuration file (default as for check-config).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Folder of scenario files.
        #[arg(long, value_name = "DIR", default_value = "tests/scenarios")]
        scenarios: PathBuf,
        /// Run without the per-door switches and belts of the configuration
        /// (the balance's information alone, docs/seat-evidence.md).
        #[arg(long)]
        without_seat_signals: bool,
    },
    /// Decode a candump log or standard input with DBC files, printing what
    /// `cantools decode` prints (or JSON lines).
    Decode {
        /// A DBC file; repeat for several, tried in order for each frame.
        #[arg(long, value_name = "FILE", required = true)]
        dbc: Vec<PathBuf>,
        /// One JSON object per frame: t, interface, id, extended, message,
        /// signals (and labels, error, remote where they apply).
        #[arg(long, conflicts_with = "single_line")]
        json: bool,
        /// Print each decoded message on the frame's line (cantools' option).
        #[arg(short = 's', long)]
        single_line: bool,
        /// Numbers instead of value-table names (cantools' option).
        #[arg(short = 'c', long)]
        no_decode_choices: bool,
        /// Accept DBC files with overlapping signals or signals past the
        /// message end (warning for each), and decode frames shorter or
        /// longer than their message (cantools' option).
        #[arg(long)]
        no_strict: bool,
        /// The log's format: candump, asc or blf (Vector), trc (PEAK) or mf4 (ASAM
        /// MDF4) (default: by its extension, .asc, .blf, .trc or .mf4; anything
        /// else candump).
        #[arg(long, value_name = "FORMAT", value_parser = log_format_parser())]
        format: Option<LogFormat>,
        /// With --json: the configuration whose inputs' E2E and SecOC checks
        /// each frame's verdict follows (fields `e2e` and `secoc`).
        #[arg(long, value_name = "FILE", requires = "json")]
        config: Option<PathBuf>,
        /// The SecOC key of the configuration's secured inputs (16 bytes, or
        /// 32 hex digits).
        #[arg(long, value_name = "FILE", requires = "config")]
        secoc_key: Option<PathBuf>,
        /// The trip counter the log's senders used (the daemon's first start
        /// is trip 1).
        #[arg(long, value_name = "N", default_value_t = 1)]
        secoc_trip: u16,
        /// The log, `candump -l` lines or candump's screen output, ASC,
        /// BLF, TRC or MF4 (default or `-`: standard input).
        #[arg(value_name = "LOG")]
        log: Option<PathBuf>,
    },
    /// Watch the `VIPE_*` broadcasts: the latest estimate with its state,
    /// sigmas and seats, and per message the frame rate, alive-counter gaps
    /// and age; redrawn in place on a terminal, JSON lines otherwise.
    Monitor {
        /// Configuration file: its output DBC and default interface (default
        /// as for check-config).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// One JSON object a line per broadcast cycle, also on a terminal.
        #[arg(long)]
        json: bool,
        /// The log's format: candump, asc or blf (Vector), trc (PEAK) or mf4 (ASAM
        /// MDF4) (default: by its extension, .asc, .blf, .trc or .mf4; anything
        /// else candump).
        #[arg(long, value_name = "FORMAT", value_parser = log_format_parser())]
        format: Option<LogFormat>,
        /// A CAN interface, a log (an existing file: candump, ASC, BLF, TRC or MF4)
        /// or `-` for standard input (default: can.output_interface).
        #[arg(value_name = "IFACE|LOG|-")]
        source: Option<String>,
        /// The key of the broadcasts' SecOC (`[can.output_secoc]`; 16 bytes,
        /// or 32 hex digits): verify each frame's authenticator.
        #[arg(long, value_name = "FILE")]
        secoc_key: Option<PathBuf>,
        /// The daemon's trip counter of the broadcasts (its first start is
        /// trip 1).
        #[arg(long, value_name = "N", default_value_t = 1)]
        secoc_trip: u16,
    },
}

/// The command line definition the binary parses, for what is generated from
/// it: the man pages and shell completions of the Debian package
/// (examples/package-docs.rs, run by systemd/build-deb.sh).
#[must_use]
pub fn command() -> clap::Command {
    <Cli as clap::CommandFactory>::command()
}

/// A mass from a scale: a positive, finite number of kg (a negative one
/// is refused by name, not taken for an option).
fn positive_kg(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(kg) if kg.is_finite() && kg > 0.0 => Ok(kg),
        Ok(_) => Err(format!(
            "{text} is not a mass: it must be a positive number of kg"
        )),
        Err(e) => Err(format!("{text} is not a number: {e}")),
    }
}

/// Parse the process arguments (exits with 2 on bad usage). `--help` and
/// `--version` are written as any output is: one that cannot be written
/// (a full disk, a closed pipe) ends with a message and exit 74.
#[must_use]
pub fn parse() -> Cli {
    use std::io::IsTerminal as _;
    match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => e.exit(),
        Err(e) => {
            let styled = e.render();
            let text = if std::io::stdout().is_terminal() {
                styled.ansi().to_string()
            } else {
                styled.to_string()
            };
            match super::print_stdout(&text) {
                Ok(()) => std::process::exit(e.exit_code()),
                Err(err) => {
                    let _ = std::io::Write::write_fmt(
                        &mut std::io::stderr(),
                        format_args!("inertiad: {err}\n"),
                    );
                    std::process::exit(74)
                }
            }
        }
    }
}

/// Run the chosen subcommand.
pub fn dispatch(cli: Cli) -> Result<(), ShellError> {
    match cli.command {
        Command::Run { config, uds_key } => daemon::run(Some(&config), uds_key.as_deref()),
        Command::CheckConfig {
            config,
            dbc_dir,
            secoc_key,
        } => check_config::run(config.as_deref(), dbc_dir.as_deref(), secoc_key.as_deref()),
        Command::Static {
            config,
            disp,
            accel,
            json,
        } => {
            let loaded = load::config_or_default(config.as_deref())?;
            let disp_mm = [disp[0], disp[1], disp[2], disp[3]];
            let accel = accel.map(|a| [a[0], a[1], a[2]]);
            static_cmd::run(&loaded, disp_mm, accel, json)
        }
        Command::Calibrate {
            config,
            mass,
            corner_loads_kg,
            json,
            output,
            format,
            log,
        } => {
            let loaded = load::config_or_default(config.as_deref())?;
            calibrate::run(
                &loaded,
                &calibrate::CalibrateOptions {
                    mass_kg: mass,
                    corner_loads_kg: corner_loads_kg.map(|w| [w[0], w[1], w[2], w[3]]),
                    json,
                    output,
                    format,
                    log,
                },
            )
        }
        Command::CalibrateRoll {
            config,
            json,
            format,
            log,
        } => {
            let loaded = load::config_or_default(config.as_deref())?;
            calibrate_roll::run(
                &loaded,
                &calibrate_roll::CalibrateRollOptions { json, format, log },
            )
        }
        Command::Replay {
            config,
            output,
            output_format,
            interface,
            json,
            plot,
            truth,
            quiet,
            parquet,
            secoc_key,
            secoc_trip,
            format,
            input,
        } => {
            let loaded = load::config_or_default(config.as_deref())?;
            replay::run(
                &loaded,
                &replay::ReplayOptions {
                    input,
                    format,
                    output,
                    output_format,
                    interface,
                    json,
                    plot,
                    truth,
                    quiet,
                    parquet,
                    secoc_key,
                    secoc_trip,
                },
            )
        }
        Command::Simulate {
            config,
            scenario,
            output,
            format,
            truth,
            start_epoch,
        } => {
            let loaded = load::config_or_default(config.as_deref())?;
            let format = load::log_format(&output, format);
            simulate::run(
                &loaded,
                &scenario,
                (&output, format),
                truth.as_deref(),
                start_epoch,
            )
        }
        Command::Report {
            config,
            scenarios,
            without_seat_signals,
        } => {
            let loaded = load::config_or_default(config.as_deref())?;
            report::run(&loaded, &scenarios, without_seat_signals)
        }
        Command::Monitor {
            config,
            json,
            format,
            source,
            secoc_key,
            secoc_trip,
        } => {
            let loaded = load::config_or_default(config.as_deref())?;
            monitor::run(
                &loaded,
                &monitor::MonitorOptions {
                    json,
                    format,
                    source,
                    secoc_key,
                    secoc_trip,
                },
            )
        }
        Command::Decode {
            dbc,
            json,
            single_line,
            no_decode_choices,
            no_strict,
            config,
            secoc_key,
            secoc_trip,
            format,
            log,
        } => decode::run(&decode::DecodeOptions {
            dbc,
            log,
            format,
            json,
            single_line,
            no_decode_choices,
            no_strict,
            config,
            secoc_key,
            secoc_trip,
        }),
    }
}
