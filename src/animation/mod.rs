//! The pendulum animation (placeholder).
