//! dexforge's CPU kernels on float slices, shared by the encoders (inference) and the policies
//! (training): one GEMM written straight into its destination, on OpenBLAS or on gemm, with
//! either operand read transposed in place ([`gemm`]); and the element-wise and row kernels
//! (GELU, softmax rows, LayerNorm rows, the attention of a qkv projection) plus zero-copy access
//! to a tensor's floats ([`elementwise`]), so that a layer's epilogue is one parallel pass over
//! the GEMM's output instead of one candle op per step.
#![warn(missing_docs)]

pub mod alloc;
pub mod elementwise;
pub mod gemm;

pub use alloc::retain_freed_memory;
pub use elementwise::{
    attention_into, bias_gelu_in_place, gelu_grad_in_place, lane_sum, layer_norm_rows,
    softmax_rows_in_place, with_f32,
};
pub use gemm::{Kernels, Stored, gemm_into, matmul_into};
