//! FMI 2.0 ABI and plant models (placeholder, being written).
