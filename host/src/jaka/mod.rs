//! The JAKA controller link.
