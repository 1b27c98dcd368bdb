//! A population of simulated walker users: each individual's traits drawn from stated
//! distributions, so an experiment walks many different people rather than three fixed ones.
//!
//! The built-in population, `goggles`, stands for the thesis's test subjects (able-bodied, wearing
//! vision-impairing goggles; ch. 6.4). Its spread of speed, sight and reactions is an assumption
//! (the thesis reports none); its route memory error was fitted so that manual walks of the
//! thesis-width course reproduce Table 6.3's manual row (docs/EXPERIMENTS.md, "The users").
//! Brake compliance is a distribution per class, because how far real users let the brakes steer
//! was never measured and it decides what braking can do.

use super::user::UserProfile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Beta, Distribution, LogNormal};
use serde::Serialize;

/// A positive trait drawn log-normally: `median` and the standard deviation of its logarithm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LogNormalTrait {
    pub median: f64,
    pub log_sd: f64,
}

impl LogNormalTrait {
    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        match LogNormal::new(self.median.ln(), self.log_sd) {
            Ok(d) => d.sample(rng),
            Err(_) => self.median,
        }
    }
}

/// How readily users let the brakes turn them (`UserProfile::brake_compliance`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
pub enum ComplianceClass {
    /// Keep steering for their route while braked: Beta(2, 6), mean 0.25.
    Low,
    /// Beta(6, 6), mean 0.5.
    Middle,
    /// Let the brakes steer: Beta(6, 2), mean 0.75.
    High,
}

impl ComplianceClass {
    pub const ALL: [ComplianceClass; 3] = [
        ComplianceClass::Low,
        ComplianceClass::Middle,
        ComplianceClass::High,
    ];

    /// The Beta distribution's (alpha, beta).
    pub fn beta(self) -> (f64, f64) {
        match self {
            ComplianceClass::Low => (2.0, 6.0),
            ComplianceClass::Middle => (6.0, 6.0),
            ComplianceClass::High => (6.0, 2.0),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ComplianceClass::Low => "low",
            ComplianceClass::Middle => "middle",
            ComplianceClass::High => "high",
        }
    }
}

/// The distributions individuals are drawn from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Population {
    pub name: String,
    /// The traits not drawn (field of view, push limit, look-ahead, ...).
    pub profile: UserProfile,
    pub preferred_speed_m_per_s: LogNormalTrait,
    pub vision_range_m: LogNormalTrait,
    pub reaction_delay_s: LogNormalTrait,
    pub perception_noise: LogNormalTrait,
    pub route_memory_error_m: LogNormalTrait,
    /// A factor on the push and steering gains (how firmly the person handles the walker).
    pub handling: LogNormalTrait,
    pub compliance: ComplianceClass,
}

/// Seeds of the trait draws and of the compliance draw, apart, so one seed is one person in every
/// compliance class except for how they take the brakes.
const TRAITS_STREAM: u64 = 0x7573_6572_5f74_7261;
const COMPLIANCE_STREAM: u64 = 0x7573_6572_5f63_6f6d;

impl Population {
    /// The thesis's goggled subjects. Medians are the `impaired` profile's; the spreads are
    /// assumptions stated here (about 12 % in speed, 25 % in sight and reactions); the route
    /// memory error's median is the fitted value.
    pub fn goggles(compliance: ComplianceClass) -> Self {
        let profile = UserProfile {
            name: "goggles".into(),
            route_memory_wavelength_m: FITTED_ROUTE_MEMORY_WAVELENGTH_M,
            ..UserProfile::impaired()
        };
        Population {
            name: "goggles".into(),
            preferred_speed_m_per_s: LogNormalTrait {
                median: profile.preferred_speed_m_per_s,
                log_sd: 0.12,
            },
            vision_range_m: LogNormalTrait {
                median: profile.vision_range_m,
                log_sd: 0.25,
            },
            reaction_delay_s: LogNormalTrait {
                median: profile.reaction_delay_s,
                log_sd: 0.25,
            },
            perception_noise: LogNormalTrait {
                median: profile.perception_noise,
                log_sd: 0.3,
            },
            route_memory_error_m: LogNormalTrait {
                median: FITTED_ROUTE_MEMORY_ERROR_M,
                log_sd: 0.4,
            },
            handling: LogNormalTrait {
                median: 1.0,
                log_sd: 0.1,
            },
            compliance,
            profile,
        }
    }

    /// The individual of `seed`: the same person for the same seed, in any run, on any thread.
    pub fn draw(&self, seed: u64) -> UserProfile {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ TRAITS_STREAM);
        let mut p = self.profile.clone();
        p.name = format!("{}-{seed}", self.name);
        p.variation = 0.0;
        p.preferred_speed_m_per_s = self.preferred_speed_m_per_s.draw(&mut rng).clamp(0.4, 1.6);
        p.vision_range_m = self.vision_range_m.draw(&mut rng).clamp(0.2, 3.0);
        p.reaction_delay_s = self.reaction_delay_s.draw(&mut rng).clamp(0.2, 2.5);
        p.perception_noise = self.perception_noise.draw(&mut rng).clamp(0.0, 1.0);
        p.route_memory_error_m = self.route_memory_error_m.draw(&mut rng).clamp(0.0, 0.6);
        let handling = self.handling.draw(&mut rng).clamp(0.6, 1.6);
        p.push_gain_n_per_m_per_s *= handling;
        p.steer_gain_n_per_rad *= handling;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ COMPLIANCE_STREAM);
        let (a, b) = self.compliance.beta();
        p.brake_compliance = Beta::new(a, b)
            .map(|d| d.sample(&mut rng))
            .unwrap_or(0.5)
            .clamp(0.0, 1.0);
        p
    }
}

/// The median route memory error fitted to Table 6.3's manual row on the thesis-width course.
pub const FITTED_ROUTE_MEMORY_ERROR_M: f64 = 0.052;
/// The shorter wavelength of that error, fitted with it.
pub const FITTED_ROUTE_MEMORY_WAVELENGTH_M: f64 = 3.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Validate, Validator};

    fn valid(p: &UserProfile) -> bool {
        let mut v = Validator::new();
        p.validate(&mut v);
        v.problems.is_empty()
    }

    #[test]
    fn one_seed_is_one_person_and_the_class_changes_only_the_compliance() {
        let low = Population::goggles(ComplianceClass::Low);
        let high = Population::goggles(ComplianceClass::High);
        assert_eq!(low.draw(7), low.draw(7));
        assert_ne!(low.draw(7), low.draw(8));
        let (a, b) = (low.draw(7), high.draw(7));
        assert_eq!(
            UserProfile {
                brake_compliance: 0.0,
                ..a.clone()
            },
            UserProfile {
                brake_compliance: 0.0,
                ..b.clone()
            }
        );
        assert!(valid(&a) && valid(&b));
    }

    /// The draws follow the stated distributions: medians, spreads and the classes' Beta means,
    /// each within four standard errors over 4,000 people.
    #[test]
    fn individuals_follow_the_stated_distributions() {
        let n = 4000;
        for class in ComplianceClass::ALL {
            let pop = Population::goggles(class);
            let people: Vec<UserProfile> = (0..n).map(|s| pop.draw(s as u64)).collect();
            assert!(people.iter().all(valid));
            let (a, b) = class.beta();
            let mean = a / (a + b);
            let sd = (a * b / ((a + b).powi(2) * (a + b + 1.0))).sqrt();
            let m = people.iter().map(|p| p.brake_compliance).sum::<f64>() / n as f64;
            assert!(
                (m - mean).abs() < 4.0 * sd / (n as f64).sqrt(),
                "{class:?}: {m} vs {mean}"
            );
            let logs = |f: fn(&UserProfile) -> f64| -> (f64, f64) {
                let v: Vec<f64> = people.iter().map(|p| f(p).ln()).collect();
                let mu = v.iter().sum::<f64>() / n as f64;
                let var = v.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (n - 1) as f64;
                (mu, var.sqrt())
            };
            for (name, f, t) in [
                (
                    "speed",
                    (|p: &UserProfile| p.preferred_speed_m_per_s) as fn(&UserProfile) -> f64,
                    pop.preferred_speed_m_per_s,
                ),
                ("vision", |p| p.vision_range_m, pop.vision_range_m),
                ("reaction", |p| p.reaction_delay_s, pop.reaction_delay_s),
                (
                    "memory",
                    |p| p.route_memory_error_m,
                    pop.route_memory_error_m,
                ),
            ] {
                let (mu, sd) = logs(f);
                // Clamping trims the far tails only (beyond 3 sd for these spreads).
                assert!(
                    (mu - t.median.ln()).abs() < 4.0 * t.log_sd / (n as f64).sqrt(),
                    "{name}: log median {mu} vs {}",
                    t.median.ln()
                );
                assert!((sd / t.log_sd - 1.0).abs() < 0.1, "{name}: log sd {sd}");
            }
        }
    }
}
