//! What handing work to the second core costs on this machine, against which a parallel line
//! search (the two long λ trials on two cores, README, Speed) would have to win: a scoped
//! thread spawned and joined, a round trip to a parked worker through a `Condvar`, and a round
//! trip to a worker that spins on an atomic. Medians of 2000 (20 000 for the spin) round trips.
//!
//! `cargo run --release -p kle3-core --example handoff_latency`

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // A scoped thread spawned and joined around a trivial closure [µs].
    let mut t = Vec::new();
    for _ in 0..2000 {
        let start = Instant::now();
        let mut x = 0u64;
        std::thread::scope(|s| {
            s.spawn(|| x += 1);
        });
        t.push(start.elapsed().as_secs_f64() * 1e6);
        std::hint::black_box(x);
    }
    println!(
        "scoped spawn + join:                  median {:7.2} µs",
        median(t)
    );

    // A parked worker woken through a Condvar and answering through it: one round trip, with
    // 100 µs between trips so that the worker is asleep (as between planning cycles).
    let pair = Arc::new((Mutex::new(0u64), Condvar::new()));
    let worker = {
        let pair = Arc::clone(&pair);
        std::thread::spawn(move || {
            let (m, c) = &*pair;
            let mut g = m.lock().unwrap();
            loop {
                while *g % 2 == 0 {
                    g = c.wait(g).unwrap();
                }
                if *g == u64::MAX {
                    break;
                }
                *g += 1;
                c.notify_all();
            }
        })
    };
    let mut t = Vec::new();
    {
        let (m, c) = &*pair;
        for _ in 0..2000 {
            std::thread::sleep(Duration::from_micros(100));
            let start = Instant::now();
            let mut g = m.lock().unwrap();
            *g += 1;
            let want = *g + 1;
            c.notify_all();
            while *g != want {
                g = c.wait(g).unwrap();
            }
            t.push(start.elapsed().as_secs_f64() * 1e6);
        }
        *m.lock().unwrap() = u64::MAX;
        c.notify_all();
    }
    worker.join().unwrap();
    println!(
        "Condvar round trip, worker parked:    median {:7.2} µs",
        median(t)
    );

    // A worker spinning on an atomic (it holds the second core the whole time).
    let flag = Arc::new(AtomicU64::new(0));
    let worker = {
        let flag = Arc::clone(&flag);
        std::thread::spawn(move || loop {
            let v = flag.load(Ordering::Acquire);
            if v == u64::MAX {
                break;
            }
            if v % 2 == 1 {
                flag.store(v + 1, Ordering::Release);
            }
            std::hint::spin_loop();
        })
    };
    let mut t = Vec::new();
    let mut v = 0;
    for _ in 0..20_000 {
        let start = Instant::now();
        v += 1;
        flag.store(v, Ordering::Release);
        while flag.load(Ordering::Acquire) != v + 1 {
            std::hint::spin_loop();
        }
        v += 1;
        t.push(start.elapsed().as_secs_f64() * 1e6);
    }
    flag.store(u64::MAX, Ordering::Release);
    worker.join().unwrap();
    println!(
        "spin round trip, worker spinning:     median {:7.2} µs",
        median(t)
    );
}
