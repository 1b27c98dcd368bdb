//! Evaluation of a localizer over a recorded dataset: metrics, tables and plots.
