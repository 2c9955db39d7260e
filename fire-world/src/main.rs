//! `fire-world`: the world process. All logic lives in the library
//! ([`fire_world::cli`]); this file only hands it the arguments.

fn main() -> std::process::ExitCode {
    fire_world::cli::main(std::env::args_os())
}
