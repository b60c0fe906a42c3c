// The tape's elementwise loops (elementwise_kernels.cc), dispatched to the best SIMD target at run
// time like the GEMM and the optimisers. Each element is computed alone by the same IEEE
// operations on every target, so every target gives the bits of the scalar loop; a sum over rows
// (col_sums) keeps its row order and runs across columns only.
#pragma once

#include <cstddef>
#include <cstdint>

namespace mf::nn::kernels {

// g[i] += e[i] (g and e do not overlap).
void add_into(float* g, const float* e, size_t n);
void add_into(double* g, const double* e, size_t n);

// gb[c] (+)= the sum of g[r][c] over r = 0, 1, ..., rows - 1 in that order (g row-major);
// gb is zeroed first unless accumulate.
void col_sums(const float* g, int rows, int cols, float* gb, bool accumulate);
void col_sums(const double* g, int rows, int cols, double* gb, bool accumulate);

// y[r][c] = max(y[r][c] + b[c], 0), NaN kept (std::max's order).
void bias_relu(float* y, int rows, int cols, const float* b);
void bias_relu(double* y, int rows, int cols, const double* b);

// y[r][c] += b[c].
void add_bias(float* y, int rows, int cols, const float* b);
void add_bias(double* y, int rows, int cols, const double* b);

// y[i] = max(y[i], 0), NaN kept.
void relu(float* y, size_t n);
void relu(double* y, size_t n);

// The activations' backward passes, written through their output y: g[i] *= act'(x[i]).
// relu: y > 0 ? g : 0; tanh: g (1 - y y); sigmoid: (g y)(1 - y); elu: y > 0 ? g : g (y + alpha).
void relu_backward(float* g, const float* y, size_t n);
void relu_backward(double* g, const double* y, size_t n);
void tanh_backward(float* g, const float* y, size_t n);
void tanh_backward(double* g, const double* y, size_t n);
void sigmoid_backward(float* g, const float* y, size_t n);
void sigmoid_backward(double* g, const double* y, size_t n);
void elu_backward(float* g, const float* y, size_t n, float alpha);
void elu_backward(double* g, const double* y, size_t n, double alpha);

// The ReLU mask and the bias gradient of a fused linear layer in one pass over a rows x cols
// gradient: g[r][c] = y[r][c] > 0 ? g[r][c] : 0, then gb[c] += g[r][c], rows in order.
void relu_backward_bias(float* g, const float* y, int rows, int cols, float* gb);
void relu_backward_bias(double* g, const double* y, int rows, int cols, double* gb);

// g[i] += e[i] s, and g[i] = e[i] s.
void add_scaled(float* g, const float* e, float s, size_t n);
void add_scaled(double* g, const double* e, double s, size_t n);
void assign_scaled(float* g, const float* e, float s, size_t n);
void assign_scaled(double* g, const double* e, double s, size_t n);

// A rows x cols block: g[r][c] += e[r][c], the rows of g ld_g apart and those of e ld_e apart.
void add_block(float* g, size_t ld_g, const float* e, size_t ld_e, int rows, int cols);
void add_block(double* g, size_t ld_g, const double* e, size_t ld_e, int rows, int cols);

// Row r of a rows x cols src is added to row idx[r] of dst, rows in order.
void scatter_add_rows(double* dst, const double* src, const int32_t* idx, int rows, int cols);
void scatter_add_rows(float* dst, const float* src, const int32_t* idx, int rows, int cols);

// Row idx[r] of src (times scale[idx[r]] unless scale is null) is added to row r of dst.
void gather_add_rows(float* dst, const float* src, const int32_t* idx, const float* scale, int rows,
                     int cols);
void gather_add_rows(double* dst, const double* src, const int32_t* idx, const double* scale,
                     int rows, int cols);

// y[r][c] *= s[r].
void scale_rows(float* y, const float* s, int rows, int cols);
void scale_rows(double* y, const double* s, int rows, int cols);

}  // namespace mf::nn::kernels
