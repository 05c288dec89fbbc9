//! LIGGGHTS 3.8.0 (DEM) files: `dump custom` snapshots, log / stdout, and `read_data` input.
//!
//! Pure readers and writers; running LIGGGHTS lives with the engines.

pub mod data;
pub mod dump;
pub mod log;

pub use data::{parse_data, read_data, DataError, DataFile, DataParticle};
pub use dump::{last_snapshot, parse_dump, read_dump, DumpError, DumpParticle, DumpSnapshot};
pub use log::{
    is_thermo_header, parse_log, parse_thermo_line, read_log, LiggghtsLog, LogError, LogWarning, LoopTime, LostAtoms,
    ThermoBlock,
};
