//! `dcoach`: the workstation command.
fn main() {
    eprintln!("dcoach: no subcommands yet");
}
