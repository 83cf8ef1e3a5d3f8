//! Tests of the design exploration.

use super::*;
use crate::record::Record;

fn space(specs: Vec<(DesignParameter, ParameterSpec)>) -> Result<DesignSpace> {
    DesignSpace::new(Hd2Dimensions::default(), specs)
}

#[test]
fn grid_is_the_product_in_order() {
    let s = space(vec![
        (DesignParameter::L2, ParameterSpec::Values(vec![0.2, 0.215])),
        (
            DesignParameter::L7,
            ParameterSpec::Values(vec![0.04, 0.05, 0.06]),
        ),
    ])
    .unwrap();
    let g = s.grid().unwrap();
    let pairs: Vec<(f64, f64)> = g.iter().map(|d| (d.l2, d.l7)).collect();
    assert_eq!(
        pairs,
        [
            (0.2, 0.04),
            (0.2, 0.05),
            (0.2, 0.06),
            (0.215, 0.04),
            (0.215, 0.05),
            (0.215, 0.06)
        ]
    );
    assert!(g.iter().all(|d| d.l3 == 0.170 && d.spacing == 0.30));
}

#[test]
fn samples_are_seeded_in_range_and_distinct_per_seed() {
    let s = space(vec![
        (
            DesignParameter::L2,
            ParameterSpec::Range { lo: 0.19, hi: 0.24 },
        ),
        (DesignParameter::L7, ParameterSpec::Values(vec![0.04, 0.05])),
    ])
    .unwrap();
    let (a, b, c) = (
        s.samples(50, 3).unwrap(),
        s.samples(50, 3).unwrap(),
        s.samples(50, 4).unwrap(),
    );
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(a.iter().all(|d| (0.19..0.24).contains(&d.l2)));
    // The order the parameters are given in does not change the draws.
    let swapped = space(vec![
        (DesignParameter::L7, ParameterSpec::Values(vec![0.04, 0.05])),
        (
            DesignParameter::L2,
            ParameterSpec::Range { lo: 0.19, hi: 0.24 },
        ),
    ])
    .unwrap();
    assert_eq!(swapped.samples(50, 3).unwrap(), a);
    assert!(a.iter().all(|d| d.l7 == 0.04 || d.l7 == 0.05));
    // Both listed values occur (a fair draw over 50 samples).
    assert!(a.iter().any(|d| d.l7 == 0.04) && a.iter().any(|d| d.l7 == 0.05));
}

#[test]
fn bad_spaces_are_errors() {
    use DesignParameter::*;
    assert!(space(vec![]).is_err());
    assert!(space(vec![(L2, ParameterSpec::Values(vec![]))]).is_err());
    assert!(space(vec![(L2, ParameterSpec::Values(vec![-0.1]))]).is_err());
    assert!(space(vec![(L2, ParameterSpec::Range { lo: 0.3, hi: 0.2 })]).is_err());
    assert!(
        space(vec![
            (L2, ParameterSpec::Values(vec![0.2])),
            (L2, ParameterSpec::Values(vec![0.3]))
        ])
        .is_err()
    );
    assert!(space(vec![(L6, ParameterSpec::Values(vec![0.0]))]).is_ok());
    let ranged = space(vec![(L2, ParameterSpec::Range { lo: 0.2, hi: 0.3 })]).unwrap();
    assert!(ranged.grid().is_err() && ranged.samples(0, 1).is_err());
    assert!(ranged.samples(MAX_DESIGNS + 1, 1).is_err());
    assert!("l9".parse::<DesignParameter>().is_err());
    assert_eq!("spacing".parse::<DesignParameter>().unwrap(), Spacing);
}

#[test]
fn design_plans_check_size_and_run_to_a_complete_report() {
    use DesignParameter::*;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let refused =
        |space: &DesignSpace, sampling, options| match DesignPlan::new(space, sampling, options) {
            Err(Error::PlanArgument { argument, .. }) => argument,
            other => panic!("not refused as a plan argument: {other:?}"),
        };
    let listed = space(vec![(L2, ParameterSpec::Values(vec![0.2, 0.215]))]).unwrap();
    let ranged = space(vec![(L2, ParameterSpec::Range { lo: 0.2, hi: 0.3 })]).unwrap();
    let coarse = ScoreOptions {
        resolution: 0.08,
        ..ScoreOptions::default()
    };
    let bad = ScoreOptions {
        threshold: 0.5,
        ..coarse
    };
    assert_eq!(refused(&listed, Sampling::Grid, bad), "options");
    assert_eq!(refused(&ranged, Sampling::Grid, coarse), "designs");
    let none = Sampling::Random {
        samples: 0,
        seed: 1,
    };
    assert_eq!(refused(&ranged, none, coarse), "samples");
    let many = Sampling::Random {
        samples: MAX_DESIGNS + 1,
        seed: 1,
    };
    assert_eq!(refused(&ranged, many, coarse), "samples");
    // Sized before it runs: 2 designs, each a sweep of 5³ poses (±0.16 m at 0.08 m).
    let plan = DesignPlan::new(&listed, Sampling::Grid, coarse).unwrap();
    let e = plan.estimate();
    assert_eq!((e.memory.count, e.files.count), (2, 2));
    let pose = std::mem::size_of::<crate::workspace::PoseMeasures>() as u128;
    assert!(e.memory.total() >= 125 * pose, "{e:?}");
    // A stop before the first design gives nothing.
    let stopped = AtomicBool::new(true);
    assert!(plan.run(&stopped, &|_| {}).is_none());
    // The report is each design's own score, in order, with the front and the summary.
    let seen = AtomicUsize::new(0);
    let never = AtomicBool::new(false);
    let report = plan
        .run(&never, &|d| {
            seen.fetch_max(d, Ordering::Relaxed);
        })
        .unwrap();
    assert_eq!(seen.load(Ordering::Relaxed), 2);
    let each: Vec<DesignScore> = plan.designs().iter().map(|d| score(*d, &coarse)).collect();
    assert_eq!(report.scores, each);
    assert_eq!(report.front, pareto(&each));
    let summary = report.summary.unwrap();
    assert_eq!((summary.designs, summary.seed), (2, None));
    assert_eq!(summary.best, each[best(&each).unwrap()]);
    assert_eq!(report.scores[0].row()[0], 0.2);
    assert_eq!(report.scores[1].row().len(), DesignScore::COLUMNS.len());
    assert_eq!(
        DesignScore::from_row(&report.scores[0].row()).unwrap(),
        report.scores[0]
    );
}

#[test]
fn pareto_front_by_hand() {
    // (1, 5) and (4, 4) and (5, 1) are each unbeaten; (3, 3) is beaten by (4, 4), (2, 5) ties
    // (1, 5) on y but has larger x, so it beats it.
    let p = [
        (1.0, 5.0),
        (4.0, 4.0),
        (3.0, 3.0),
        (5.0, 1.0),
        (2.0, 5.0),
        (f64::NAN, 9.0),
    ];
    assert_eq!(pareto_front(&p), vec![3, 1, 4]);
    assert!(pareto_front(&[]).is_empty());
}
