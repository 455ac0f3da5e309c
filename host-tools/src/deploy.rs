//! `dcoach deploy --host USER@ROBOT`: builds the static robot binary, bundles
//! it with its configuration, models, a systemd unit, a container run line
//! and the install/rollback scripts, copies it with the system's `scp`, and
//! installs it with `ssh` into a versioned directory behind a `current` link.
//!
//! Robot layout (ROOT is empty on the robot; tests set it):
//! ```text
//! $ROOT/opt/dcoach/releases/<version>/   one directory per release
//! $ROOT/opt/dcoach/current  -> releases/<version>
//! $ROOT/opt/dcoach/previous -> releases/<older>   (what rollback.sh restores)
//! $ROOT/var/lib/dcoach/{checkpoints,logs}         kept across releases
//! $ROOT/etc/systemd/system/dcoach-robot.service
//! ```

use clap::Args as ClapArgs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Arguments of `dcoach deploy`.
#[derive(ClapArgs)]
pub struct Args {
    /// The robot, as ssh takes it (keys only: ssh runs with BatchMode=yes).
    #[arg(long)]
    host: String,
    /// Rust target of the robot: aarch64-unknown-linux-musl (DB21, 64-bit Pi)
    /// or armv7-unknown-linux-musleabihf (DB18/DB19).
    #[arg(long, default_value = "aarch64-unknown-linux-musl")]
    target: String,
    /// Write the bundle and print the steps; copy and run nothing.
    #[arg(long)]
    dry_run: bool,
    /// Use this robot binary instead of building one.
    #[arg(long)]
    binary: Option<PathBuf>,
    /// The robot's configuration (robot.toml).
    #[arg(long, default_value = "robot.toml")]
    config: PathBuf,
    /// Duckietown kinematics calibration (YAML), if any.
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Frozen encoder model, if the preset sees through the camera.
    #[arg(long)]
    encoder: Option<PathBuf>,
    /// A policy model to start from, if any.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// Release name (default: crate version, git commit, UTC time).
    #[arg(long)]
    version: Option<String>,
    /// Where the bundle is written.
    #[arg(long, default_value = "target/deploy")]
    out: PathBuf,
    /// Arguments of dcoach-robot in the systemd unit and the container line.
    #[arg(
        long,
        default_value = "--config /opt/dcoach/current/config/robot.toml --checkpoint-dir /var/lib/dcoach/checkpoints --checkpoint-every 60 --keep 5 --log /var/lib/dcoach/logs"
    )]
    robot_args: String,
    /// Instead of deploying, switch the robot back to its previous release.
    #[arg(long)]
    rollback: bool,
}

const INSTALL_SH: &str = r#"#!/bin/sh
# Installs this bundle: $ROOT/opt/dcoach/releases/<version>, flips `current`
# (the old one becomes `previous`), installs the systemd unit and, on the
# robot itself (ROOT empty), restarts the service.
set -eu
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=${ROOT:-}
VERSION=$(cat "$HERE/VERSION")
BASE="$ROOT/opt/dcoach"
(cd "$HERE" && sha256sum -c --quiet MANIFEST.sha256) || { echo "install: bundle damaged (checksums differ); copy it again" >&2; exit 1; }
mkdir -p "$BASE/releases" "$ROOT/var/lib/dcoach/checkpoints" "$ROOT/var/lib/dcoach/logs" "$ROOT/etc/systemd/system"
DEST="$BASE/releases/$VERSION"
rm -rf "$DEST.tmp"
mkdir -p "$DEST.tmp"
cp -R "$HERE"/. "$DEST.tmp"/
chmod 755 "$DEST.tmp/bin/dcoach-robot" "$DEST.tmp/install.sh" "$DEST.tmp/rollback.sh" "$DEST.tmp/docker-run.sh"
rm -rf "$DEST"
mv "$DEST.tmp" "$DEST"
OLD=$(readlink "$BASE/current" 2>/dev/null || true)
if [ -n "$OLD" ] && [ "$OLD" != "releases/$VERSION" ]; then
  ln -sfn "$OLD" "$BASE/previous.tmp" && mv -T "$BASE/previous.tmp" "$BASE/previous"
fi
ln -sfn "releases/$VERSION" "$BASE/current.tmp" && mv -T "$BASE/current.tmp" "$BASE/current"
cp "$DEST/systemd/dcoach-robot.service" "$ROOT/etc/systemd/system/dcoach-robot.service"
if [ -z "$ROOT" ] && command -v systemctl >/dev/null 2>&1; then
  systemctl daemon-reload
  systemctl enable dcoach-robot.service
  systemctl restart dcoach-robot.service
fi
echo "installed $VERSION (previous: ${OLD:-none})"
"#;

const ROLLBACK_SH: &str = r#"#!/bin/sh
# Switches `current` back to `previous` (and `previous` to what was current,
# so running it again rolls forward), then restarts the service.
set -eu
ROOT=${ROOT:-}
BASE="$ROOT/opt/dcoach"
PREV=$(readlink "$BASE/previous" 2>/dev/null) || { echo "rollback: no previous release in $BASE" >&2; exit 1; }
CUR=$(readlink "$BASE/current")
ln -sfn "$PREV" "$BASE/current.tmp" && mv -T "$BASE/current.tmp" "$BASE/current"
ln -sfn "$CUR" "$BASE/previous.tmp" && mv -T "$BASE/previous.tmp" "$BASE/previous"
if [ -z "$ROOT" ] && command -v systemctl >/dev/null 2>&1; then
  systemctl restart dcoach-robot.service
fi
echo "rolled back to ${PREV#releases/} (was ${CUR#releases/})"
"#;

fn unit(robot_args: &str) -> String {
    format!(
        "[Unit]\n\
Description=D-COACH agent (dcoach-robot)\n\
After=network-online.target\n\
\n\
[Service]\n\
ExecStart=/opt/dcoach/current/bin/dcoach-robot {robot_args}\n\
# SIGTERM: the agent stops the motors and writes a checkpoint before exit.\n\
KillSignal=SIGTERM\n\
TimeoutStopSec=15\n\
Restart=on-failure\n\
RestartSec=2\n\
\n\
[Install]\n\
WantedBy=multi-user.target\n"
    )
}

fn docker_run(robot_args: &str) -> String {
    format!(
        "#!/bin/sh\n\
# Duckietown's docker setup: the static binary runs in any image; privileged\n\
# with host networking and /dev for I2C, camera and gamepad, like Duckietown's\n\
# own containers. Checkpoints and logs live on the host in /var/lib/dcoach.\n\
IMAGE=${{IMAGE:-duckietown/dt-commons:daffy-arm64v8}}\n\
exec docker run -d --name dcoach-robot --restart unless-stopped --privileged --network host \\\n  \
-v /opt/dcoach:/opt/dcoach:ro -v /var/lib/dcoach:/var/lib/dcoach -v /dev:/dev \\\n  \
--entrypoint /opt/dcoach/current/bin/dcoach-robot \"$IMAGE\" {robot_args}\n"
    )
}

fn sh(cmd: &mut Command, what: &str) -> Result<String, String> {
    let out = cmd
        .output()
        .map_err(|e| format!("{what}: cannot run: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{what} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn default_version() -> String {
    let git = Command::new("git")
        .args(["rev-parse", "--short=10", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "nogit".into());
    let now = Command::new("date")
        .args(["-u", "+%Y%m%dT%H%M%SZ"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    format!("{}-{git}-{now}", env!("CARGO_PKG_VERSION"))
}

fn copy(from: &Path, to: &Path, what: &str) -> Result<(), String> {
    std::fs::copy(from, to)
        .map(|_| ())
        .map_err(|e| format!("{what} {}: {e}", from.display()))
}

fn strip_tool(target: &str) -> Option<&'static str> {
    match target {
        "aarch64-unknown-linux-musl" => Some("aarch64-linux-gnu-strip"),
        "armv7-unknown-linux-musleabihf" => Some("arm-linux-gnueabihf-strip"),
        _ => None,
    }
}

/// Writes the bundle directory and tarball; returns the tarball's path and the release name.
fn bundle(a: &Args) -> Result<(PathBuf, String), String> {
    let version = a.version.clone().unwrap_or_else(default_version);
    if version.is_empty() || version.contains(['/', ' ', '\'', '"']) {
        return Err(format!(
            "--version \"{version}\": use letters, digits, '.', '-', '_'"
        ));
    }
    let binary = match &a.binary {
        Some(b) => b.clone(),
        None => {
            println!("building: cargo build --release -p dcoach-robot --bin dcoach-robot --no-default-features --features drivers --target {}", a.target);
            let st = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
                .args([
                    "build",
                    "--release",
                    "-p",
                    "dcoach-robot",
                    "--bin",
                    "dcoach-robot",
                    "--no-default-features",
                    "--features",
                    "drivers",
                    "--target",
                    &a.target,
                ])
                .status()
                .map_err(|e| format!("cannot run cargo: {e}"))?;
            if !st.success() {
                return Err(format!("the robot build for {} failed", a.target));
            }
            let dir = std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| "target".into());
            PathBuf::from(dir)
                .join(&a.target)
                .join("release/dcoach-robot")
        }
    };
    let name = format!("dcoach-{version}");
    let stage = a.out.join(&name);
    let _ = std::fs::remove_dir_all(&stage);
    for d in ["bin", "config", "models", "systemd"] {
        std::fs::create_dir_all(stage.join(d))
            .map_err(|e| format!("--out {}: {e}", a.out.display()))?;
    }
    copy(&binary, &stage.join("bin/dcoach-robot"), "robot binary")?;
    if let Some(tool) = strip_tool(&a.target) {
        // Debug info stays on the workstation; a missing strip tool only costs size.
        let _ = Command::new(tool)
            .arg(stage.join("bin/dcoach-robot"))
            .stderr(std::process::Stdio::null())
            .status();
    }
    copy(&a.config, &stage.join("config/robot.toml"), "--config")?;
    if let Some(c) = &a.calibration {
        copy(c, &stage.join("config/calibration.yaml"), "--calibration")?;
    }
    if let Some(e) = &a.encoder {
        copy(e, &stage.join("models/encoder.dcm"), "--encoder")?;
    }
    if let Some(p) = &a.policy {
        copy(p, &stage.join("models/policy.dcm"), "--policy")?;
    }
    let files: [(&str, String); 5] = [
        ("systemd/dcoach-robot.service", unit(&a.robot_args)),
        ("docker-run.sh", docker_run(&a.robot_args)),
        ("install.sh", INSTALL_SH.into()),
        ("rollback.sh", ROLLBACK_SH.into()),
        ("VERSION", format!("{version}\n")),
    ];
    for (p, text) in &files {
        std::fs::write(stage.join(p), text)
            .map_err(|e| format!("{}: {e}", stage.join(p).display()))?;
    }
    for p in [
        "bin/dcoach-robot",
        "install.sh",
        "rollback.sh",
        "docker-run.sh",
    ] {
        sh(Command::new("chmod").arg("755").arg(stage.join(p)), "chmod")?;
    }
    let list = sh(
        Command::new("sh")
            .arg("-c")
            .arg("find . -type f ! -name MANIFEST.sha256 | LC_ALL=C sort | xargs sha256sum")
            .current_dir(&stage),
        "sha256sum",
    )?;
    std::fs::write(stage.join("MANIFEST.sha256"), list + "\n").map_err(|e| e.to_string())?;
    let tarball = a.out.join(format!("{name}-{}.tar.gz", a.target));
    sh(
        Command::new("tar")
            .arg("-czf")
            .arg(&tarball)
            .arg("-C")
            .arg(&a.out)
            .arg(&name),
        "tar",
    )?;
    Ok((tarball, version))
}

/// The ssh options: keys only, never a password prompt.
const SSH_OPTS: [&str; 4] = ["-o", "BatchMode=yes", "-o", "ConnectTimeout=10"];

/// Runs `dcoach deploy`.
pub fn run(a: Args) -> Result<(), String> {
    if a.host.is_empty() || a.host.starts_with('-') || a.host.contains(char::is_whitespace) {
        return Err(format!("--host \"{}\": expected USER@ROBOT", a.host));
    }
    if a.rollback {
        let remote = "sudo /opt/dcoach/current/rollback.sh";
        let mut c = Command::new("ssh");
        c.args(SSH_OPTS).arg(&a.host).arg(remote);
        if a.dry_run {
            println!(
                "would run: ssh {} {} '{remote}'",
                SSH_OPTS.join(" "),
                a.host
            );
            return Ok(());
        }
        println!("{}", sh(&mut c, "ssh")?);
        return Ok(());
    }
    let (tarball, version) = bundle(&a)?;
    let file = tarball
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let remote = format!(
        "set -e; cd /tmp && rm -rf dcoach-{version} && tar -xzf {file} && sudo ./dcoach-{version}/install.sh && rm -rf {file} dcoach-{version}"
    );
    let size = std::fs::metadata(&tarball).map(|m| m.len()).unwrap_or(0);
    println!(
        "bundle: {} ({size} bytes), release {version}",
        tarball.display()
    );
    if a.dry_run {
        println!(
            "would run: scp {} {} {}:/tmp/{file}",
            SSH_OPTS.join(" "),
            tarball.display(),
            a.host
        );
        println!(
            "would run: ssh {} {} '{remote}'",
            SSH_OPTS.join(" "),
            a.host
        );
        println!(
            "rollback: dcoach deploy --host {} --rollback (runs /opt/dcoach/current/rollback.sh)",
            a.host
        );
        return Ok(());
    }
    sh(
        Command::new("scp")
            .args(SSH_OPTS)
            .arg(&tarball)
            .arg(format!("{}:/tmp/{file}", a.host)),
        "scp",
    )?;
    println!(
        "{}",
        sh(
            Command::new("ssh").args(SSH_OPTS).arg(&a.host).arg(&remote),
            "ssh"
        )?
    );
    Ok(())
}
