fn main() -> std::process::ExitCode {
    launch::cli::main(std::env::args_os())
}
