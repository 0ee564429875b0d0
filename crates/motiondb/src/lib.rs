//! Motion data management (book ch 6): automatic segmentation of long
//! captures into actions and key-frame extraction.
//!
//! # Book
//! - §6.1: segmentation (coarse + ISOMAP/k-means; PCA, PPCA, GMM baselines); spec 06 §1.
//! - §6.2: key-frames by layered curve simplification; spec 06 §2.
#![deny(missing_docs)]
