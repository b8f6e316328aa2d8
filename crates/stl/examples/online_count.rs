//! Pushes N samples of two signals through the online monitor of a formula: the program
//! `bench/online_icount.sh` runs under callgrind at two N to count instructions per sample.
//!
//! `cargo run --release -p stl --example online_count -- N ["FORMULA"]`

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let text = args.next().unwrap_or_else(|| "G[0,210] F[0,90] (x <= 1 | y >= 2)".to_owned());
    let f = match stl::parse(&text) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{}", e.render(&text));
            std::process::exit(2);
        }
    };
    let mut m = stl::OnlineMonitor::new(&f, &["x", "y"]).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 1.0
    };
    let (mut decided, mut satisfied) = (0usize, 0usize);
    let start = std::time::Instant::now();
    for _ in 0..n {
        let sample = [next(), next()];
        match m.push(&sample) {
            Ok(v) => {
                decided += v.len();
                satisfied += v.iter().filter(|v| v.satisfied).count();
            }
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(2);
            }
        }
    }
    let wall = start.elapsed();
    decided += m.finish().len();
    println!(
        "{n} samples, {decided} verdicts ({satisfied} satisfied before finish), {:.1} ns per sample",
        wall.as_secs_f64() * 1e9 / n as f64
    );
}
