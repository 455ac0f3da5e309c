//! Writes Duckie camera frames as PGM files (for looking at the renderer):
//! `cargo run -p dcoach-sims --example duckie_frame -- OUT_DIR [SEED] [N]`.

use dcoach_sims::duckie::{DuckieConfig, DuckieWorld, LaneFollower};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = std::path::PathBuf::from(args.first().map(String::as_str).unwrap_or("."));
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4);
    std::fs::create_dir_all(&dir).unwrap();
    let mut w = DuckieWorld::new(DuckieConfig::default(), seed);
    let f = LaneFollower::default();
    let kin = w.cfg.actual;
    let mut buf = vec![0u8; w.frame_len()];
    let m = *w.renderer().model();
    for k in 0..n {
        for _ in 0..20 {
            let a = f.action(w.track(), &w.pose, w.s, &kin);
            let (l, r) = kin.action_to_wheels(a[0], a[1]);
            if w.step_wheels(l, r).end.is_some() {
                w.reset();
            }
        }
        w.render(&mut buf);
        let mut out = format!("P5\n{} {}\n255\n", m.width, m.height_px).into_bytes();
        out.extend_from_slice(&buf);
        let p = dir.join(format!("duckie_{k:02}.pgm"));
        std::fs::write(&p, out).unwrap();
        println!("{} track {} d {:+.3}", p.display(), w.track().name, w.d);
    }
}
