//! The estimator core (paper section 3, DESIGN.md section 3).

pub mod allocation;
pub mod corner_force;
pub mod lowpass;
pub mod luggage;
pub mod mass_properties;
pub mod moment_balance;
pub mod occupant;
