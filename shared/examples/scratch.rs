use shared::*;
fn main() {
    for v in Variant::ALL {
        let t = std::time::Instant::now();
        let w = World::build(v, KitchenConfig::default());
        let good = w.state_ids().filter(|&s| w.is_good(s)).count();
        println!(
            "{v}: states {} L {} max {} good {} in {:?}",
            w.state_count(),
            w.shortest_solution(),
            w.max_actions(),
            good,
            t.elapsed()
        );
        println!(
            "{:?}",
            w.solution().iter().map(|a| a.to_string()).collect::<Vec<_>>()
        );
    }
    let w = World::get(Variant::Online);
    for c in Condition::ALL {
        let mut tot = 0;
        let mut fails = 0;
        let mut trials = 0;
        let mut sc = 0;
        for seed in 0..100 {
            let plan = simulate::Plan {
                condition: c,
                teacher: simulate::Teacher::Expert,
                seed,
                timing: Default::default(),
                stop: Default::default(),
            };
            let log = simulate::play(w, &plan);
            let m = measures(w, c, &log).unwrap();
            tot += m.actions;
            fails += m.failures;
            trials += m.trials;
            sc += m.score.unwrap();
        }
        println!(
            "{c}: actions {} F {} trials {} score {}",
            tot as f64 / 100.0,
            fails as f64 / 100.0,
            trials as f64 / 100.0,
            sc as f64 / 100.0
        );
    }
}
