//! The simulator: recorded drives of a known loaded vehicle, to validate the
//! estimator against a truth it did not make (being assembled).

pub mod anthropometry;
pub mod manoeuvre;
pub mod ride_model;
pub mod road;
pub mod scenario;
