fn main() {
    use shepherd::experiments::*;
    use shepherd::LoopConfig;
    let preset: game_model::PresetName = std::env::args().nth(1).unwrap_or("paper".into()).parse().unwrap();
    let n: u64 = std::env::args().nth(2).unwrap_or("20".into()).parse().unwrap();
    let mut rules = preset.rules();
    if let Ok(v) = std::env::var("NOISE") { rules.robots.noise_max_heading_change = v.parse::<f64>().unwrap().to_radians(); }
    if let Ok(v) = std::env::var("SPEED") { rules.drone.max_horizontal_speed = v.parse().unwrap(); }
    let mut cfg = LoopConfig::new(rules);
    if let Ok(v) = std::env::var("SPEED") { cfg.planner.cruise_speed = v.parse().unwrap(); }
    let (f, rep) = fit_predictor(&cfg, 400, 1);
    println!("fit {:?} cov {:.3} {:.3} failures {}", f.predictor, rep.coverage_fit, rep.coverage_fresh, rep.failures);
    let lut = build_lut(&cfg.rules, &f.predictor, 1200, 1, &|_| {}).unwrap();
    for spec in [PolicySpec::PaperLut(lut), PolicySpec::Rollout { predictor: f.predictor.clone(), params: Default::default() }] {
        let eps = run_batch(&cfg, &spec, &(1..=n).collect::<Vec<_>>(), &|| {});
        let s = summarize(&eps);
        println!("{}: herded {:.2} [{}..{}] d {:.1} lost {:.2} stalled {:.2} coll {} x{:.0}", spec.name(), s.herded_mean, s.herded_min, s.herded_max, s.driven_distance_mean_m, s.lost_mean, s.stalled_mean, s.collisions_total, s.times_real_time);
    }
}
