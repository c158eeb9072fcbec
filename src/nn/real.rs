//! [`Real`]: the scalar the networks are generic over, a [`Float`] with its matrix product
//! and row reductions. Kept apart from [`Float`] so that the kernels below it need only the
//! arithmetic, and nothing in `nn` goes in a circle.

use super::float::Float;
use super::gemm::Gemm;
use super::reduce::RowReduce;

/// A scalar the networks run in: `f32` for training, `f64` for gradient checks.
pub trait Real: Float + Gemm + RowReduce {}

impl<T: Float + Gemm + RowReduce> Real for T {}
