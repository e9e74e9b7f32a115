//! `cosim-host`: runs one FMU instance for a `cosim` master that isolates its FMUs
//! (`master.isolation = "process"`), speaking the pipe protocol of `cosim::host::protocol` on
//! its standard input and output. Not meant to be started by hand.

fn main() -> std::process::ExitCode {
    cosim::host::server::main()
}
