//! shaper
