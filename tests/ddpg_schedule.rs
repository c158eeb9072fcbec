//! Pins the original's exact noise schedule: in every original run sigma after epoch 1 is
//! 0.2 / 1.01^18 and after epoch 2 is 0.2 / 1.01^38 (the first two cycles have too little
//! memory to adapt, and every early action distance is above delta = 0.2).

use wsrl::arch::Arch;
use wsrl::ddpg::{DdpgConfig, MemorySink, RunSetup, Trainer, rng::original_seed};
use wsrl::env::Robot;

#[test]
fn sigma_after_two_epochs_matches_the_original_logs_on_every_robot() {
    for robot in Robot::ALL {
        let setup = RunSetup {
            robot,
            arch: Arch::Baseline,
            cfg: DdpgConfig::default(),
            seed: original_seed(0),
        };
        let mut trainer = Trainer::new(setup).expect("trainer builds");
        let mut sink = MemorySink::default();
        trainer.train(2, &mut sink).expect("two epochs train");
        let sigma: Vec<f64> = sink.records.iter().map(|r| r.param_noise_sigma).collect();
        eprintln!("{robot}: sigma after epochs 1, 2 = {sigma:?}");
        assert!(
            (sigma[0] - 0.2 / 1.01f64.powi(18)).abs() < 1e-9,
            "{robot} epoch 1: {}",
            sigma[0]
        );
        assert!(
            (sigma[1] - 0.2 / 1.01f64.powi(38)).abs() < 1e-9,
            "{robot} epoch 2: {}",
            sigma[1]
        );
        assert!((sigma[0] - 0.16720346).abs() < 1e-8);
        assert!((sigma[1] - 0.13703067).abs() < 1e-8);
        assert_eq!(sink.records[1].step, 2000);
        assert_eq!(sink.records[1].eval_returns.len(), 5);
    }
}
