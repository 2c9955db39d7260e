//! `base-station`: a thin shell over [`base_station::cli`] (STYLE 2).

fn main() -> std::process::ExitCode {
    base_station::cli::main(std::env::args_os())
}
