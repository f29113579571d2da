//! What runs produce: summaries (JSON), time series (CSV) and tables.

pub mod summary;
