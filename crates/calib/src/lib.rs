//! Camera models and calibration (book 2.1.3.1, 3.2.1, 4.3; Zhang 1998).
#![deny(missing_docs)]
