//! Fixed-size fully connected networks with const-generic shapes.
//!
//! Weights are stored input-major (`w[i][j]` connects input `i` to output
//! `j`) so the forward pass adds whole rows and vectorises across outputs
//! while each output's sum keeps the order `b + x0*w0 + x1*w1 + ...` on
//! every target.

use crate::math::{axpy, dot, tanh, LANES};
use bytemuck::{Pod, Zeroable};
use rand::{Rng, RngExt};

/// A dense layer `I → O` (weights input-major, then biases).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Dense<const I: usize, const O: usize> {
    /// Weights: `w[i][j]` from input `i` to output `j`.
    pub w: [[f32; O]; I],
    /// Biases, one per output.
    pub b: [f32; O],
}

// SAFETY: `repr(C)` struct made only of `f32` arrays: no padding, every bit
// pattern valid, all-zero valid.
unsafe impl<const I: usize, const O: usize> Zeroable for Dense<I, O> {}
unsafe impl<const I: usize, const O: usize> Pod for Dense<I, O> {}

impl<const I: usize, const O: usize> Dense<I, O> {
    /// Glorot-uniform weights (limit `sqrt(6 / (I + O))`), zero biases; draws
    /// `I * O` numbers from `rng` in row order.
    pub fn glorot_uniform<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let limit = libm::sqrtf(6.0 / (I + O) as f32);
        for row in self.w.iter_mut() {
            for w in row.iter_mut() {
                *w = rng.random_range(-limit..limit);
            }
        }
        self.b = [0.0; O];
    }

    /// `out = tanh(W^T x + b)`.
    #[inline]
    pub fn forward_tanh(&self, x: &[f32; I], out: &mut [f32; O]) {
        *out = self.b;
        for (xi, row) in x.iter().zip(self.w.iter()) {
            axpy(*xi, row, out);
        }
        for o in out.iter_mut() {
            *o = tanh(*o);
        }
    }

    /// Accumulates this layer's gradient for pre-activation error `dz` and
    /// input `x` into `grad`.
    #[inline]
    pub fn accumulate_grad(x: &[f32; I], dz: &[f32; O], grad: &mut Self) {
        for (xi, grow) in x.iter().zip(grad.w.iter_mut()) {
            axpy(*xi, dz, grow);
        }
        axpy(1.0, dz, &mut grad.b);
    }

    /// `dx[i] = sum_j w[i][j] * dz[j]` (fixed-order dot per input).
    #[inline]
    pub fn backprop_input(&self, dz: &[f32; O], dx: &mut [f32; I]) {
        for (d, row) in dx.iter_mut().zip(self.w.iter()) {
            *d = dot(row, dz);
        }
    }
}

/// Post-activation values of one forward pass (kept for the backward pass).
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct Activations<const I: usize, const H1: usize, const H2: usize, const O: usize> {
    /// The input.
    pub x: [f32; I],
    /// First hidden layer after tanh.
    pub h1: [f32; H1],
    /// Second hidden layer after tanh.
    pub h2: [f32; H2],
    /// Output after tanh, in [-1, 1].
    pub y: [f32; O],
}

// SAFETY: as for `Dense`.
unsafe impl<const I: usize, const H1: usize, const H2: usize, const O: usize> Zeroable
    for Activations<I, H1, H2, O>
{
}

/// Backward-pass scratch of the two hidden layers.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct Scratch<const H1: usize, const H2: usize, const O: usize> {
    dz3: [f32; O],
    dh2: [f32; H2],
    dh1: [f32; H1],
}

// SAFETY: as for `Dense`.
unsafe impl<const H1: usize, const H2: usize, const O: usize> Zeroable for Scratch<H1, H2, O> {}

/// The D-COACH policy network: `I → H1 tanh → H2 tanh → O tanh`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Mlp<const I: usize, const H1: usize, const H2: usize, const O: usize> {
    /// Input to first hidden layer.
    pub l1: Dense<I, H1>,
    /// First to second hidden layer.
    pub l2: Dense<H1, H2>,
    /// Second hidden layer to output.
    pub l3: Dense<H2, O>,
}

// SAFETY: `repr(C)` of `Pod` layers, each a whole number of `f32`s.
unsafe impl<const I: usize, const H1: usize, const H2: usize, const O: usize> Zeroable
    for Mlp<I, H1, H2, O>
{
}
unsafe impl<const I: usize, const H1: usize, const H2: usize, const O: usize> Pod
    for Mlp<I, H1, H2, O>
{
}

impl<const I: usize, const H1: usize, const H2: usize, const O: usize> Mlp<I, H1, H2, O> {
    /// Number of parameters (weights and biases).
    pub const PARAMS: usize = I * H1 + H1 + H1 * H2 + H2 + H2 * O + O;
    /// Layer widths `[I, H1, H2, O]`.
    pub const SHAPE: [u32; 4] = [I as u32, H1 as u32, H2 as u32, O as u32];

    /// Glorot-uniform initialisation of all three layers in order.
    pub fn init<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        self.l1.glorot_uniform(rng);
        self.l2.glorot_uniform(rng);
        self.l3.glorot_uniform(rng);
    }

    /// All parameters as one flat slice (layer by layer, weights then biases).
    pub fn params(&self) -> &[f32] {
        bytemuck::cast_slice(core::slice::from_ref(self))
    }

    /// All parameters as one flat mutable slice.
    pub fn params_mut(&mut self) -> &mut [f32] {
        bytemuck::cast_slice_mut(core::slice::from_mut(self))
    }

    /// Sets every parameter to zero.
    pub fn zero(&mut self) {
        self.params_mut().fill(0.0);
    }

    /// Forward pass; fills `act` (input copied in, output in `act.y`).
    #[inline]
    pub fn forward(&self, x: &[f32; I], act: &mut Activations<I, H1, H2, O>) {
        act.x = *x;
        self.l1.forward_tanh(x, &mut act.h1);
        self.l2.forward_tanh(&act.h1, &mut act.h2);
        self.l3.forward_tanh(&act.h2, &mut act.y);
    }

    /// Backward pass for `dy = dL/dy` (post-tanh output error) of the pass in
    /// `act`; adds the parameter gradient into `grad`.
    pub fn backward(
        &self,
        act: &Activations<I, H1, H2, O>,
        dy: &[f32; O],
        grad: &mut Self,
        s: &mut Scratch<H1, H2, O>,
    ) {
        for ((dz, d), y) in s.dz3.iter_mut().zip(dy.iter()).zip(act.y.iter()) {
            *dz = *d * (1.0 - *y * *y);
        }
        Dense::accumulate_grad(&act.h2, &s.dz3, &mut grad.l3);
        self.l3.backprop_input(&s.dz3, &mut s.dh2);
        for (d, h) in s.dh2.iter_mut().zip(act.h2.iter()) {
            *d *= 1.0 - *h * *h;
        }
        Dense::accumulate_grad(&act.h1, &s.dh2, &mut grad.l2);
        self.l2.backprop_input(&s.dh2, &mut s.dh1);
        for (d, h) in s.dh1.iter_mut().zip(act.h1.iter()) {
            *d *= 1.0 - *h * *h;
        }
        Dense::accumulate_grad(&act.x, &s.dh1, &mut grad.l1);
    }
}

const _: () = assert!(LANES == 8);
