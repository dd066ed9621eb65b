//! Memory and threads through the FMI 2.0 ABI (issue 5, item 6): determinism of the
//! coupled plant and controller across threads, serialization into a new instance, FMU
//! states, fmi2Reset and several instances in one process, bit for bit over every Real
//! variable of both FMUs after every step. The cases are shared with FMI 3.0
//! (`abi_conformance::coupled`, run here as `shared::*`; `memory_threads3.rs` runs them
//! through FMI 3.0). The leak check is `tests/valgrind.sh`.

use abi_conformance::Fmu;

abi_conformance::shared_memory_thread_tests!(Fmu);
