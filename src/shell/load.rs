//! Reading configuration files, their DBCs and candump logs, and handing
//! them to the core.

use super::ShellError;
use crate::codec::{Database, LoadOptions, Loaded};
use crate::config::{Config, REFERENCE_TOML};
use crate::gateway::Gateway;
use crate::logs::{LogFormat, Looks, Reader};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use std::fs::{File, OpenOptions};
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Largest configuration or scenario file read, bytes (the reference
/// configuration is 20 kB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Largest DBC file read, bytes (a whole vehicle's is a few MB).
pub const MAX_DBC_BYTES: u64 = 16 << 20;
/// Largest state file read, bytes (an estimate and a boarding ledger are a
/// few kB).
pub const MAX_STATE_BYTES: u64 = 1 << 20;
/// Largest truth file read, bytes (a drive's is about 1 kB).
pub const MAX_TRUTH_BYTES: u64 = 16 << 20;

/// Why a file where a file is expected was not read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Opening or reading failed (missing included).
    #[error("cannot read: {0}")]
    Io(#[from] io::Error),
    /// A FIFO, device, socket or directory where a regular file belongs.
    #[error("cannot read: {0}, not a regular file")]
    NotRegular(&'static str),
    /// Larger than the limit.
    #[error("larger than {max} bytes")]
    TooLarge {
        /// The limit, bytes.
        max: u64,
    },
}

impl ReadError {
    /// Whether the file does not exist.
    #[must_use]
    pub fn is_missing(&self) -> bool {
        matches!(self, Self::Io(e) if e.kind() == io::ErrorKind::NotFound)
    }
}

/// The whole of the regular file at `path`, at most `max` bytes. It is
/// opened without blocking (`O_NONBLOCK`: opening a FIFO would wait for a
/// writer) and refused at once when it is not a regular file, before
/// anything is read; one that grows past `max` while read is refused too.
///
/// # Errors
/// It cannot be read, is not a regular file, or is larger than `max`.
pub fn read_regular(path: &Path, max: u64) -> Result<Vec<u8>, ReadError> {
    let file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let meta = file.metadata()?;
    let ft = meta.file_type();
    if !ft.is_file() {
        // Worded as the system words EISDIR.
        return Err(ReadError::NotRegular(if ft.is_dir() {
            "Is a directory"
        } else if ft.is_fifo() {
            "Is a FIFO"
        } else if ft.is_socket() {
            "Is a socket"
        } else {
            "Is a device"
        }));
    }
    if meta.len() > max {
        return Err(ReadError::TooLarge { max });
    }
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(ReadError::TooLarge { max });
    }
    Ok(bytes)
}

/// As [`read_regular`], as UTF-8 text.
///
/// # Errors
/// As [`read_regular`], or the bytes are not UTF-8.
pub fn read_text(path: &Path, max: u64) -> Result<String, ReadError> {
    String::from_utf8(read_regular(path, max)?)
        .map_err(|e| ReadError::Io(io::Error::new(io::ErrorKind::InvalidData, e.utf8_error())))
}

/// Where a daemon looks for its configuration by default.
pub const DEFAULT_CONFIG_PATH: &str = "/etc/inertiad/inertiad.toml";

/// A configuration and where it came from.
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The validated configuration.
    pub config: Config,
    /// The file it was read from (`None`: the embedded reference vehicle).
    pub path: Option<PathBuf>,
}

impl LoadedConfig {
    /// A name for messages: the path, or `<builtin reference vehicle>`.
    pub fn source_name(&self) -> String {
        self.path.as_ref().map_or_else(
            || "<builtin reference vehicle>".to_owned(),
            |p| p.display().to_string(),
        )
    }
}

/// Load `path`, or when absent the installed default if there is one, else the
/// embedded reference vehicle (so the tools work on a fresh checkout).
pub fn config_or_default(path: Option<&Path>) -> Result<LoadedConfig, ShellError> {
    match path {
        Some(p) => config_from(p),
        None if Path::new(DEFAULT_CONFIG_PATH).exists() => {
            config_from(Path::new(DEFAULT_CONFIG_PATH))
        }
        None => Ok(LoadedConfig {
            config: Config::from_toml_str(REFERENCE_TOML, "<builtin>")
                .map_err(|e| ShellError::Internal(e.to_string()))?,
            path: None,
        }),
    }
}

/// Load and validate one file.
pub fn config_from(path: &Path) -> Result<LoadedConfig, ShellError> {
    let text = read_text(path, MAX_CONFIG_BYTES)
        .map_err(|e| ShellError::Config(format!("{}: {e}", path.display())))?;
    config_from_text(&text, path)
}

/// Validate `text` as the configuration file at `path` (which need not
/// exist yet: its folder is where its relative DBC paths start).
pub fn config_from_text(text: &str, path: &Path) -> Result<LoadedConfig, ShellError> {
    let config = Config::from_toml_str(text, &path.display().to_string())
        .map_err(|e| ShellError::Config(e.to_string()))?;
    Ok(LoadedConfig {
        config,
        path: Some(path.to_owned()),
    })
}

/// The reference vehicle's input DBC, embedded for the built-in configuration.
pub const REFERENCE_INPUT_DBC: &str = include_str!("../../dbc/reference_vehicle.dbc");
/// The daemon's output DBC, embedded for the built-in configuration.
pub const REFERENCE_OUTPUT_DBC: &str = include_str!("../../dbc/inertiad.dbc");

/// Load one DBC file strictly.
pub fn dbc_from(path: &Path) -> Result<Database, ShellError> {
    dbc_with(path, LoadOptions::default()).map(|l| l.database)
}

/// Load one DBC file with `options`: the database and the warnings of a
/// non-strict load; every problem of the file in the error.
pub fn dbc_with(path: &Path, options: LoadOptions) -> Result<Loaded, ShellError> {
    let bytes = read_regular(path, MAX_DBC_BYTES)
        .map_err(|e| ShellError::Config(format!("{}: {e}", path.display())))?;
    Database::load_bytes(&bytes, &path.display().to_string(), options)
        .map_err(|e| ShellError::Config(e.to_string()))
}

/// The input and output DBCs of a configuration: its `can.input_dbc` and
/// `can.output_dbc`, relative to the configuration file's folder; the
/// embedded copies for the built-in configuration.
pub fn dbcs(loaded: &LoadedConfig) -> Result<(Database, Database), ShellError> {
    dbcs_in(loaded, None)
}

/// As [`dbcs`], or with `dbc_dir` each DBC read by its file name from that
/// folder instead: how a configuration that names the DBCs' installed paths
/// (`/usr/share/inertiad/dbc/…`) is checked before it is installed. An error
/// names the configuration, the key and the DBC file.
pub fn dbcs_in(
    loaded: &LoadedConfig,
    dbc_dir: Option<&Path>,
) -> Result<(Database, Database), ShellError> {
    let c = &loaded.config.can;
    let located = |named: &str| located_dbc(loaded, dbc_dir, named);
    let read = |key: &str, named: &str| {
        dbc_from(&located(named))
            .map_err(|e| ShellError::Config(format!("{}: {key}: {e}", loaded.source_name())))
    };
    if loaded.path.is_none() && dbc_dir.is_none() {
        let input = Database::from_dbc_str(REFERENCE_INPUT_DBC, "dbc/reference_vehicle.dbc")
            .map_err(|e| ShellError::Internal(e.to_string()))?;
        let output = Database::from_dbc_str(REFERENCE_OUTPUT_DBC, "dbc/inertiad.dbc")
            .map_err(|e| ShellError::Internal(e.to_string()))?;
        return Ok((input, output));
    }
    Ok((
        read("can.input_dbc", &c.input_dbc)?,
        read("can.output_dbc", &c.output_dbc)?,
    ))
}

/// Where a DBC named `named` by the configuration is read from.
fn located_dbc(loaded: &LoadedConfig, dbc_dir: Option<&Path>, named: &str) -> PathBuf {
    match (dbc_dir, &loaded.path) {
        (Some(dir), _) => dir.join(Path::new(named).file_name().unwrap_or(named.as_ref())),
        (None, Some(path)) => path.parent().unwrap_or(Path::new(".")).join(named),
        (None, None) => PathBuf::from(named),
    }
}

/// Every file a configuration is read from, as the inputs a command's
/// outputs must not replace (`src/shell/atomic.rs`): the configuration
/// itself and the DBCs it names (none for the built-in one, whose DBCs are
/// embedded).
#[must_use]
pub fn config_inputs(loaded: &LoadedConfig) -> Vec<(&'static str, PathBuf)> {
    let Some(path) = &loaded.path else {
        return Vec::new();
    };
    let c = &loaded.config.can;
    vec![
        ("--config", path.clone()),
        ("can.input_dbc", located_dbc(loaded, None, &c.input_dbc)),
        ("can.output_dbc", located_dbc(loaded, None, &c.output_dbc)),
    ]
}

/// The gateway of a configuration and its DBCs, seeded from
/// `estimator.seed`: the one construction `run`, `replay` and `check-config`
/// share, so that what one accepts the others accept. `source` names the
/// configuration in the error.
pub fn gateway(
    config: &Config,
    source: &str,
    input_db: Database,
    output_db: Database,
) -> Result<Gateway, ShellError> {
    Gateway::new(
        config,
        input_db,
        output_db,
        ChaCha8Rng::seed_from_u64(config.estimator.seed),
    )
    .map_err(|e| ShellError::Config(format!("{source}: {e}")))
}

/// A log's bytes: a file (which can seek) or standard input (which
/// cannot: seeking it is `Unsupported`, and an MF4 reader reads on forward).
pub enum LogBytes {
    /// A file.
    File(BufReader<File>),
    /// Standard input.
    Stdin(BufReader<io::Stdin>),
}

impl Read for LogBytes {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            Self::File(r) => r.read(buf),
            Self::Stdin(r) => r.read(buf),
        }
    }
}

impl BufRead for LogBytes {
    fn fill_buf(&mut self) -> io::Result<&[u8]> {
        match self {
            Self::File(r) => r.fill_buf(),
            Self::Stdin(r) => r.fill_buf(),
        }
    }
    fn consume(&mut self, n: usize) {
        match self {
            Self::File(r) => r.consume(n),
            Self::Stdin(r) => r.consume(n),
        }
    }
}

impl Seek for LogBytes {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        match self {
            Self::File(r) => r.seek(pos),
            Self::Stdin(_) => Err(io::ErrorKind::Unsupported.into()),
        }
    }
}

/// A log to read: the file at `path`, or standard input for `-`,
/// buffered, with the file's size when it has one (for a progress bar).
///
/// # Errors
/// The file cannot be opened.
pub fn log_reader(path: &Path) -> Result<(LogBytes, Option<u64>), ShellError> {
    const BUFFER: usize = 1 << 16;
    if path.as_os_str() == "-" {
        return Ok((
            LogBytes::Stdin(BufReader::with_capacity(BUFFER, io::stdin())),
            None,
        ));
    }
    let f = File::open(path).map_err(|e| {
        let message = format!("{}: cannot open: {e}", path.display());
        if e.kind() == io::ErrorKind::NotFound {
            ShellError::Missing(message)
        } else {
            ShellError::Data(message)
        }
    })?;
    let size = f.metadata().ok().map(|m| m.len());
    Ok((LogBytes::File(BufReader::with_capacity(BUFFER, f)), size))
}

/// A log opened for reading in its format.
pub struct LogInput {
    /// The records and bad lines (`Send`: replay reads in a thread of its
    /// own).
    pub reader: Reader<LogBytes>,
    /// The file's size, bytes (none for standard input).
    pub size: Option<u64>,
    /// The format read.
    pub format: LogFormat,
    /// The first bytes of the input, for the message about a file none of
    /// whose lines could be read ([`unreadable_log`]).
    pub head: Vec<u8>,
}

/// The format a log is read or written in: `--format` if given, else the
/// file name's extension (`.asc`, `.trc`; anything else candump).
#[must_use]
pub fn log_format(path: &Path, flag: Option<LogFormat>) -> LogFormat {
    flag.unwrap_or_else(|| LogFormat::from_file_name(&path.to_string_lossy()))
}

/// Opens a log (`-`: standard input) to read in `format` (see
/// [`log_format`]), keeping its first bytes.
pub fn log_input(path: &Path, format: Option<LogFormat>) -> Result<LogInput, ShellError> {
    /// Enough of the start of a file to tell what it is.
    const HEAD: usize = 512;
    let (mut reader, size) = log_reader(path)?;
    let format = log_format(path, format);
    let head = reader
        .fill_buf()
        .map(|b| b[..b.len().min(HEAD)].to_vec())
        .map_err(|e| ShellError::Data(format!("{}:1: cannot read: {e}", path.display())))?;
    Ok(LogInput {
        reader: Reader::seekable(format, reader),
        size,
        format,
        head,
    })
}

/// The error for a log with bad lines and not one frame: bad input (exit
/// 65), saying what the file looks like when that is not the format read.
#[must_use]
pub fn unreadable_log(
    path: &Path,
    format: LogFormat,
    head: &[u8],
    bad_lines: u64,
    first_bad: &str,
) -> ShellError {
    let looks = Looks::sniff(head);
    let read_as = match looks {
        Looks::Text(f) => Some(f),
        Looks::Blf => Some(LogFormat::Blf),
        _ => None,
    };
    let hint = match read_as {
        Some(f) if f == format => String::new(),
        Some(f) => format!(
            "; it {looks} (read it with --format {} or name it .{})",
            f.name(),
            if f == LogFormat::Candump {
                "log"
            } else {
                f.name()
            }
        ),
        _ => format!("; it {looks}"),
    };
    // A binary log's bad parts are objects or stretches of bytes.
    let parts = if format.is_binary() { "parts" } else { "lines" };
    ShellError::Data(format!(
        "{}: not one of its {bad_lines} {parts} is a frame of a {format} (first: {first_bad}){hint}",
        path.display()
    ))
}

/// Largest SecOC key file read, bytes (the key is 16 bytes or 32 hex
/// digits).
const MAX_KEY_BYTES: u64 = 4096;

/// Where the SecOC keys come from.
#[derive(Debug, Clone, Copy)]
pub enum SecOcKeySource<'a> {
    /// `$CREDENTIALS_DIRECTORY/<name>` for each secured input (`run`
    /// under systemd).
    Credentials,
    /// One file for every secured input (`--secoc-key FILE`).
    File(&'a Path),
}

/// The 128-bit key in the file at `path`: 16 raw bytes, or 32 hexadecimal
/// digits with whitespace around them. The error never quotes the file.
///
/// # Errors
/// It cannot be read, or holds something else.
pub fn read_secoc_key(path: &Path) -> Result<[u8; 16], String> {
    let bytes =
        read_regular(path, MAX_KEY_BYTES).map_err(|e| format!("{}: {e}", path.display()))?;
    if bytes.trim_ascii() == super::daemon::diagnostics::NO_SECRET.as_bytes() {
        return Err(format!(
            "{}: no key installed (the unit's SetCredential= fallback `none`; put the key in \
             /etc/inertiad/secoc-key)",
            path.display()
        ));
    }
    super::daemon::diagnostics::parse_secret(&bytes).ok_or_else(|| {
        format!(
            "{}: must hold 32 hexadecimal digits or 16 bytes (the AES-128 key)",
            path.display()
        )
    })
}

/// The keys of the secured inputs of `config` (`[can.<role>.secoc]`), by
/// credential name, trip counter 0 (the daemon sets its own). No secured
/// input: no keys, nothing read.
///
/// # Errors
/// A key that is missing or unreadable, as a configuration error naming the
/// input's key and the file (never the key).
pub fn secoc_keys(
    config: &Config,
    source: SecOcKeySource<'_>,
) -> Result<crate::gateway::SecOcKeys, ShellError> {
    let mut keys = crate::gateway::SecOcKeys::new(0);
    // The secured inputs' keys, then the synchronisation message's.
    let named = config
        .can
        .inputs()
        .filter_map(|input| Some((input.key("secoc.key"), &input.secoc?.key)))
        .chain(
            config
                .can
                .secoc_sync
                .as_ref()
                .map(|s| ("can.secoc_sync.key".to_owned(), &s.key)),
        )
        .chain(
            config
                .can
                .output_secoc
                .as_ref()
                .map(|s| ("can.output_secoc.key".to_owned(), &s.key)),
        );
    for (at, name) in named {
        if keys.get(name).is_some() {
            continue;
        }
        let path = match source {
            SecOcKeySource::File(p) => p.to_path_buf(),
            SecOcKeySource::Credentials => match std::env::var_os("CREDENTIALS_DIRECTORY") {
                Some(dir) => PathBuf::from(dir).join(name),
                None => {
                    return Err(ShellError::Config(format!(
                        "{at}: the key credential `{name}` is missing: $CREDENTIALS_DIRECTORY is \
                         not set (LoadCredential={name}:/etc/inertiad/secoc-key in the unit)"
                    )));
                }
            },
        };
        let key = read_secoc_key(&path)
            .map_err(|e| ShellError::Config(format!("{at}: the key `{name}` is missing: {e}")))?;
        keys.insert(name, key);
    }
    Ok(keys)
}

/// Whether any input of `config` is secured with SecOC.
#[must_use]
pub fn has_secoc(config: &Config) -> bool {
    config.can.inputs().any(|i| i.secoc.is_some()) || config.can.output_secoc.is_some()
}
