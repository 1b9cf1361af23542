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
mod ending;
mod exit_codes;
mod external;
mod fake;
mod falsify;
mod faults;
mod hardware;
mod held_verified;
mod input_bounds;
mod invariance;
mod json_contract;
mod knobs;
mod link;
mod lockstep;
mod map;
mod own_law;
mod plots;
mod python;
mod qualify;
mod realtime;
mod records;
mod reliability;
mod replay;
mod run_folder;
mod shm_security;
mod ux;
mod vector;
mod verdict;
mod verify;
