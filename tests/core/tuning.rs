//! The tuning job: determinism across thread counts, and fuzzy PD beating PD on the
//! paper's objective at equal bounds.

use crate::common::{paper, physical};
use rpp_control::tune::job::run_stage;
use rpp_control::tune::objective::Stage;
use rpp_control::tune::presets::TuneSettings;

fn small_paper(seed: u64, iterations: usize) -> TuneSettings {
    let mut s = TuneSettings::paper(seed);
    s.pso.max_iterations = iterations;
    s
}

#[test]
fn same_seed_gives_the_same_gains_bit_for_bit_with_1_and_2_threads() {
    let p = paper();
    let s = small_paper(11, 6);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run_stage(&s, &p, Stage::FuzzyPd, &mut ()).unwrap())
    };
    let (a, b) = (run(1), run(2));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.pso.best_x), bits(&b.pso.best_x));
    assert_eq!(a.cost.to_bits(), b.cost.to_bits());
    for (x, y) in a.pso.history.iter().zip(&b.pso.history) {
        assert_eq!(x.best_cost.to_bits(), y.best_cost.to_bits());
        assert_eq!(x.mean_cost.to_bits(), y.mean_cost.to_bits());
    }
    // another seed explores elsewhere
    let c = run_stage(&small_paper(12, 6), &p, Stage::FuzzyPd, &mut ()).unwrap();
    assert_ne!(bits(&a.pso.best_x), bits(&c.pso.best_x));
}

#[test]
fn fuzzy_pd_beats_pd_on_the_paper_objective_at_equal_bounds() {
    let p = paper();
    let s = small_paper(3, 25);
    // equal bounds: every P-type variable in the same range, every D-type in the same range
    assert_eq!(s.pd_bounds.upper[0], s.fuzzy_bounds.upper[0]);
    assert_eq!(s.pd_bounds.upper[3], s.fuzzy_bounds.upper[6]);
    let pd = run_stage(&s, &p, Stage::Pd, &mut ()).unwrap();
    let fz = run_stage(&s, &p, Stage::FuzzyPd, &mut ()).unwrap();
    assert!(fz.cost < 0.9 * pd.cost, "fuzzy {} vs PD {}", fz.cost, pd.cost);
    // the winners stay inside their bounds
    for (x, (lo, hi)) in fz
        .pso
        .best_x
        .iter()
        .zip(s.fuzzy_bounds.lower.iter().zip(&s.fuzzy_bounds.upper))
    {
        assert!(x >= lo && x <= hi);
    }
    // the reported cost is the objective: theta1 IAE in deg*s plus d2 and d3 in m*s
    let m = &pd.metrics[0];
    let manual = m.iae_theta1_deg_s + m.joints[1].iae + m.joints[2].iae;
    assert!((manual - pd.cost).abs() < 1e-12);
}

#[test]
fn shipped_tuned_gains_reproduce_their_recorded_objective() {
    use rpp_control::gains::GainSet;
    use rpp_control::tune::job::build_problem;
    let p = physical();
    for (file, stage) in [
        ("launch_scripts/config/tuned_fuzzy_pd.yaml", Stage::FuzzyPd),
        ("launch_scripts/config/tuned_pd.yaml", Stage::Pd),
    ] {
        let g = GainSet::from_file(file.as_ref(), "/rpp_controller").unwrap();
        assert_eq!(g.provenance["preset"], "default");
        let seed: u64 = g.provenance["seed"].parse().unwrap();
        let recorded: f64 = g.provenance["objective"].parse().unwrap();
        let settings = TuneSettings::default_robust(seed, p.links[2].mass_kg);
        let problem = build_problem(&settings, &p, stage);
        let x = stage.encode(&g.gains).unwrap();
        let (cost, _) = problem.evaluate(&x);
        assert_eq!(
            cost.to_bits(),
            recorded.to_bits(),
            "{file}: {cost} vs recorded {recorded}"
        );
    }
}
