//! PGEP
