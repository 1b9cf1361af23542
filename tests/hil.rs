//! tauguard's integration tests: they start the real processes over real
//! iceoryx2 shared memory (no mock transport).

mod util;

mod abuse;
mod access;
mod architecture;
mod bench;
mod cli;
mod conformance;
mod deadline;
mod delay;
mod driver;
mod exit_codes;
mod external;
mod fake;
mod falsify;
mod faults;
mod hardware;
mod held_verified;
mod invariance;
mod knobs;
mod link;
mod lockstep;
mod map;
mod own_law;
mod python;
mod realtime;
mod records;
mod reliability;
mod replay;
mod ux;
mod vector;
mod verdict;
mod verify;
