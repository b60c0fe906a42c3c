#include "graph/executor.h"

#include <tbb/blocked_range.h>
#include <tbb/flow_graph.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <exception>
#include <new>
#include <stdexcept>

#include "base/happens_before.h"

namespace mf {

Executor::~Executor() = default;

GraphInstance::GraphInstance(const GraphSpec& spec, int graph_index)
    : spec_(spec), graph_index_(graph_index) {
  for (const NodeSpec& ns : spec_.nodes) entries_.push_back(ns.entry);
}

GraphInstance::~GraphInstance() {
  (void)close();
}

void GraphInstance::clear_stats() {
  for (auto& s : stats_) s = NodeStats{};
}

namespace {

std::string node_prefix(const GraphSpec& g, const NodeSpec& ns, int64_t tick) {
  return "graph '" + g.name + "' tick " + std::to_string(tick) + ": node '" + ns.id + "' (" +
         ns.op + ")";
}

void prepare_value(Value& v, const PortSpec& p) {
  v.kind = value_kind_of(p.type_key);
}

// Outputs whose shape was not static at validation (inputs of unknown shape) are sized from the
// actual input shapes, now that every upstream node is open.
// Sizes an output tensor once in open(); a shape too large for memory is an error naming it
// (Tensor::resize throws: the allocation's failure must not go unnoticed).
Status allocate_output(Tensor& t, DType dt, const Shape& shape) {
  try {
    t.resize(dt, shape);
  } catch (const std::bad_alloc&) {
    return Status::error("cannot allocate " + shape.to_string() + " (" +
                         std::to_string(shape.numel()) + " elements of 4 bytes): out of memory");
  } catch (const std::length_error& e) {
    return Status::error(e.what());
  }
  return Status();
}

Status resolve_runtime_shapes(const NodeSpec& ns, NodeBinding& b, std::vector<Value>& outs) {
  const OperatorContract& oc = ns.contract();
  bool missing = false;
  for (size_t o = 0; o < oc.outputs.size(); ++o)
    missing = missing || (!b.static_output_known[o] &&
                          value_kind_of(oc.outputs[o].type_key) == ValueKind::kTensor &&
                          !oc.outputs[o].shape.empty());
  if (!missing) return Status();
  for (size_t k = 0; k < oc.inputs.size(); ++k) {
    const Value* v = b.inputs[k];
    const auto& dims = oc.inputs[k].shape;
    if (v == nullptr || v->kind != ValueKind::kTensor || ns.inputs[k].delayed) continue;
    if (static_cast<int>(dims.size()) != v->tensor.rank()) continue;
    for (size_t d = 0; d < dims.size(); ++d) {
      auto syms = dim_symbols(dims[d]);
      if (syms.size() == 1 && syms[0] == dims[d] && !b.symbols.contains(dims[d]))
        (void)b.symbols.bind(dims[d], v->tensor.dim(static_cast<int>(d)));
    }
  }
  for (size_t o = 0; o < oc.outputs.size(); ++o) {
    if (b.static_output_known[o] || oc.outputs[o].shape.empty()) continue;
    DType dt;
    if (!dtype_of(oc.outputs[o].type_key, &dt)) continue;
    Shape s;
    bool known = true;
    for (const auto& dim : oc.outputs[o].shape) {
      auto v = eval_dim(dim, b.symbols);
      if (!v) {
        known = false;
        break;
      }
      s.push_back(*v);
    }
    if (!known) continue;
    b.static_output_known[o] = true;
    b.static_output_shapes[o] = s;
    MF_RETURN_IF_ERROR(
        allocate_output(outs[o].tensor, dt, s).with_prefix("output '" + oc.outputs[o].name + "'"));
  }
  return Status();
}

}  // namespace

Status GraphInstance::open(const std::vector<Resource*>& resources,
                           const std::vector<ResourceSpec>& rspecs, const TickInfo& open_tick) {
  const size_t n = spec_.nodes.size();
  ops_.resize(n);
  bindings_.resize(n);
  outputs_.resize(n);
  stats_.assign(n, NodeStats{});
  opened_.assign(n, false);
  // Outputs first (stable addresses: vectors are never resized after this).
  for (size_t i = 0; i < n; ++i) {
    const NodeSpec& ns = spec_.nodes[i];
    const OperatorContract& oc = ns.contract();
    outputs_[i].resize(oc.outputs.size());
    for (size_t o = 0; o < oc.outputs.size(); ++o) {
      prepare_value(outputs_[i][o], oc.outputs[o]);
      DType dt;
      if (ns.out_known[o] && dtype_of(oc.outputs[o].type_key, &dt)) {
        if (Status st = allocate_output(outputs_[i][o].tensor, dt, ns.out_shapes[o]); !st.ok())
          return st.with_prefix("opening graph '" + spec_.name + "': node '" + ns.id +
                                "': output '" + oc.outputs[o].name + "'");
      }
    }
  }
  // Bindings, with delay buffers for delayed inputs.
  for (size_t i = 0; i < n; ++i) {
    const NodeSpec& ns = spec_.nodes[i];
    const OperatorContract& oc = ns.contract();
    NodeBinding& b = bindings_[i];
    b.node_id = ns.id;
    b.graph_name = spec_.name;
    b.contract = &oc;
    b.params = &ns.params;
    b.outputs = &outputs_[i];
    b.symbols = ns.symbols;
    b.static_output_shapes = ns.out_shapes;
    b.static_output_known = ns.out_known;
    b.block_rows = spec_.block_rows;
    b.inputs.assign(oc.inputs.size(), nullptr);
    for (size_t k = 0; k < ns.inputs.size(); ++k) {
      const InputSource& in = ns.inputs[k];
      if (in.node < 0) continue;
      const Value* src = &outputs_[static_cast<size_t>(in.node)][static_cast<size_t>(in.port)];
      if (in.delayed) {
        auto buf = std::make_unique<Value>();
        buf->copy_from(*src);
        buf->fill_zero();
        delay_copies_.emplace_back(src, buf.get());
        b.inputs[k] = buf.get();
        delay_buffers_.push_back(std::move(buf));
      } else {
        b.inputs[k] = src;
      }
    }
    b.resources.assign(oc.resources.size(), nullptr);
    for (size_t s = 0; s < ns.resources.size(); ++s)
      if (ns.resources[s] >= 0) b.resources[s] = resources[static_cast<size_t>(ns.resources[s])];
  }
  (void)rspecs;
  // Create and open in topological order.
  for (int idx : spec_.topo) {
    const size_t i = static_cast<size_t>(idx);
    const NodeSpec& ns = spec_.nodes[i];
    const std::string prefix =
        "opening graph '" + spec_.name + "': node '" + ns.id + "' (" + ns.op + ")";
    Result<std::unique_ptr<Operator>> made = Status::error("factory failed");
    try {
      made = ns.entry->factory();
    } catch (const std::exception& e) {
      made = Status::error(std::string("factory threw: ") + e.what());
    } catch (...) {
      made = Status::error("factory threw an unknown exception");
    }
    if (!made.ok()) return made.status().with_prefix(prefix);
    if (!made.value()) return Status::error("factory returned null").with_prefix(prefix);
    ops_[i] = std::move(made.value());
    NodeBinding& b = bindings_[i];
    if (Status st = resolve_runtime_shapes(ns, b, outputs_[i]); !st.ok())
      return st.with_prefix(prefix);
    // Resource types are checked once here.
    for (size_t s = 0; s < b.resources.size(); ++s)
      if (b.resources[s] == nullptr)
        return Status::error("resource slot '" + ns.contract().resources[s].slot + "' is unbound")
            .with_prefix(prefix);
    OpenContext ctx(&b, &open_tick);
    Status st;
    try {
      st = open_operator(*ops_[i], ctx);
    } catch (const std::exception& e) {
      st = Status::error(std::string("open threw: ") + e.what());
    } catch (...) {
      st = Status::error("open threw an unknown exception");
    }
    if (!st.ok()) return st.with_prefix(prefix);
    opened_[i] = true;
    const OperatorContract& oc = ns.contract();
    for (size_t o = 0; o < oc.outputs.size(); ++o) {
      const Value& v = outputs_[i][o];
      if (v.kind != value_kind_of(oc.outputs[o].type_key) ||
          (v.kind == ValueKind::kTensor && v.tensor.type_key() != oc.outputs[o].type_key))
        return Status::error("open() left output '" + oc.outputs[o].name + "' as " +
                             std::string(v.type_key()) + ", contract says " +
                             oc.outputs[o].type_key)
            .with_prefix(prefix);
      if (b.static_output_known[o] && v.tensor.shape() != b.static_output_shapes[o])
        return Status::error("open() allocated output '" + oc.outputs[o].name + "' as " +
                             v.tensor.shape().to_string() + ", contract says " +
                             b.static_output_shapes[o].to_string())
            .with_prefix(prefix);
    }
    // Row blocking from the first connected tensor input, else the first tensor output.
    int64_t rows = -1;
    for (size_t k = 0; k < b.inputs.size() && rows < 0; ++k)
      if (b.inputs[k] && b.inputs[k]->kind == ValueKind::kTensor) rows = b.inputs[k]->tensor.rows();
    for (size_t o = 0; o < outputs_[i].size() && rows < 0; ++o)
      if (outputs_[i][o].kind == ValueKind::kTensor) rows = outputs_[i][o].tensor.rows();
    b.total_rows = rows < 0 ? 0 : rows;
    b.num_blocks =
        oc.shardable && b.total_rows > 0 ? (b.total_rows + b.block_rows - 1) / b.block_rows : 1;
  }
  reset_delays();
  return Status();
}

void GraphInstance::reset_delays() {
  for (auto& [src, dst] : delay_copies_) {
    dst->copy_from(*src);
    dst->fill_zero();
  }
}

Status GraphInstance::close() {
  Status first;
  for (size_t i = 0; i < ops_.size(); ++i) {
    if (!opened_.empty() && opened_[i] && ops_[i]) {
      Status st;
      try {
        st = ops_[i]->close();
      } catch (...) {
        st = Status::error("close threw");
      }
      if (!st.ok() && first.ok()) first = st.with_prefix("node '" + spec_.nodes[i].id + "'");
      opened_[i] = false;
    }
  }
  return first;
}

void GraphInstance::end_tick() {
  for (auto& [src, dst] : delay_copies_) dst->copy_from(*src);
}

Status GraphInstance::run_node(int n, const TickInfo& tick, bool parallel_blocks,
                               TraceRecorder* trace) {
  const size_t i = static_cast<size_t>(n);
  NodeBinding& b = bindings_[i];
  Operator* op = ops_[i].get();
  const int64_t t0 = trace ? trace->now_ns() : 0;
  const auto c0 = std::chrono::steady_clock::now();
  Status st;
  try {
    if (b.contract->shardable && b.num_blocks > 1) {
      const int64_t nb = b.num_blocks, br = b.block_rows, total = b.total_rows;
      auto block = [&](int64_t k) -> Status {
        RowRange r{k * br, std::min(total, (k + 1) * br), k};
        ProcessContext ctx(&b, &tick, r);
        return op->process(ctx);
      };
      if (parallel_blocks) {
        // First error in block order wins, so the message is thread-count independent.
        Status first_err;
        int64_t first_k = -1;
        std::mutex mu;
        const char to_join = 0;
        auto blocks = [&](int64_t begin, int64_t end) {
          for (int64_t k = begin; k < end; ++k) {
            Status s;
            try {
              s = block(k);
            } catch (const std::exception& e) {
              s = Status::error(std::string("process threw: ") + e.what());
            }
            if (!s.ok()) {
              std::lock_guard<std::mutex> lock(mu);
              if (first_k < 0 || k < first_k) {
                first_k = k;
                first_err = s.with_prefix("block " + std::to_string(k));
              }
            }
          }
          tsan_release(&to_join);
        };
        // Hand-offs inside TBB, for ThreadSanitizer (base/happens_before.h): this thread to each
        // block (through `blocks` itself, the one thing TBB copies into every split task) and
        // each block to the join (`to_join`: another object, so that blocks stay unordered).
        tsan_release(&blocks);
        tbb::parallel_for(
            tbb::blocked_range<int64_t>(0, nb, 1),
            [&blocks](const tbb::blocked_range<int64_t>& r) {
              tsan_acquire(&blocks);
              blocks(r.begin(), r.end());
            },
            tbb::simple_partitioner());
        tsan_acquire(&to_join);
        if (first_k >= 0) st = first_err;
      } else {
        for (int64_t k = 0; k < nb && st.ok(); ++k) {
          st = block(k);
          if (!st.ok()) st = st.with_prefix("block " + std::to_string(k));
        }
      }
    } else {
      ProcessContext ctx(&b, &tick, RowRange{0, b.total_rows, 0});
      st = op->process(ctx);
    }
    if (st.ok()) {
      ProcessContext ctx(&b, &tick, RowRange{0, b.total_rows, 0});
      st = op->finish(ctx);
    }
  } catch (const std::exception& e) {
    st = Status::error(std::string("threw: ") + e.what());
  } catch (...) {
    st = Status::error("threw an unknown exception");
  }
  const auto c1 = std::chrono::steady_clock::now();
  const int64_t dur = std::chrono::duration_cast<std::chrono::nanoseconds>(c1 - c0).count();
  stats_[i].calls += 1;
  stats_[i].total_ns += dur;
  if (trace) {
    int tid = tbb::this_task_arena::current_thread_index();
    if (tid < 0) tid = 0;
    trace->record(TraceEvent{graph_index_, n, tid, tick.tick, t0, dur});
  }
  if (!st.ok()) return st.with_prefix(node_prefix(spec_, spec_.nodes[i], tick.tick));
  return st;
}

// ---------------------------------------------------------------------------------------------

namespace {

class SerialExecutor final : public Executor {
 public:
  SerialExecutor(GraphInstance& g, TraceRecorder* trace) : g_(g), trace_(trace) {}
  Status run(const TickInfo& tick) override {
    for (int n : g_.spec().topo) {
      Status st = g_.run_node(n, tick, false, trace_);
      if (!st.ok()) return st;
    }
    g_.end_tick();
    return Status();
  }
  const char* name() const override { return "serial"; }

 private:
  GraphInstance& g_;
  TraceRecorder* trace_;
};

}  // namespace

std::unique_ptr<Executor> make_serial_executor(GraphInstance& graph, TraceRecorder* trace) {
  return std::make_unique<SerialExecutor>(graph, trace);
}

class TbbArena {
 public:
  explicit TbbArena(int threads) : threads_(threads), arena_(threads) { arena_.initialize(); }
  tbb::task_arena& arena() { return arena_; }
  int threads() const { return threads_; }

 private:
  int threads_;
  tbb::task_arena arena_;
};

std::shared_ptr<TbbArena> make_tbb_arena(int threads) {
  return std::make_shared<TbbArena>(threads < 1 ? 1 : threads);
}

int tbb_arena_threads(const TbbArena& arena) {
  return arena.threads();
}

namespace {

// For ThreadSanitizer (base/happens_before.h): the graph's nodes, with their captured state,
// built by one thread, run on TBB's workers, which may have started long before. A node has to
// acquire before it can read anything of its own, so this sync object is static: one for every
// TbbExecutor (it orders any executor's build before any node's run, nothing more).
const char kTsanBuilt = 0;

class TbbExecutor final : public Executor {
 public:
  TbbExecutor(GraphInstance& g, std::shared_ptr<TbbArena> arena, TraceRecorder* trace)
      : g_(g), arena_(std::move(arena)), trace_(trace) {
    arena_->arena().execute([&] { build(); });
  }

  ~TbbExecutor() override {
    arena_->arena().execute([&] {
      graph_->wait_for_all();
      nodes_.clear();
      start_.reset();
      graph_.reset();
    });
  }

  Status run(const TickInfo& tick) override {
    tick_ = tick;
    failed_.store(false, std::memory_order_relaxed);
    tsan_release(&to_nodes_);
    arena_->arena().execute([&] {
      start_->try_put(tbb::flow::continue_msg());
      graph_->wait_for_all();
    });
    for (const char& done : node_done_) tsan_acquire(&done);
    if (failed_.load(std::memory_order_acquire)) {
      arena_->arena().execute([&] { graph_->reset(); });
      return error_;
    }
    g_.end_tick();
    return Status();
  }

  const char* name() const override { return "tbb"; }

 private:
  void build() {
    using tbb::flow::continue_msg;
    using tbb::flow::continue_node;
    graph_ = std::make_unique<tbb::flow::graph>();
    start_ = std::make_unique<tbb::flow::broadcast_node<continue_msg>>(*graph_);
    const auto& spec = g_.spec();
    nodes_.resize(spec.nodes.size());
    node_done_ = std::vector<char>(spec.nodes.size(), 0);
    for (int n : spec.topo) {
      nodes_[static_cast<size_t>(n)] =
          std::make_unique<continue_node<continue_msg>>(*graph_, [this, n](const continue_msg&) {
            tsan_acquire(&kTsanBuilt);  // before reading this lambda's captures
            const size_t i = static_cast<size_t>(n);
            tsan_acquire(&to_nodes_);
            for (int p : g_.spec().preds[i]) tsan_acquire(&node_done_[static_cast<size_t>(p)]);
            struct Done {  // also when run_node throws past us
              const char* sync;
              ~Done() { tsan_release(sync); }
            } done{&node_done_[i]};
            if (failed_.load(std::memory_order_acquire)) return continue_msg();
            Status st = g_.run_node(n, tick_, true, trace_);
            if (!st.ok()) {
              std::lock_guard<std::mutex> lock(mu_);
              if (!failed_.load(std::memory_order_relaxed)) {
                error_ = st;
                failed_.store(true, std::memory_order_release);
              }
            }
            return continue_msg();
          });
    }
    for (int n : spec.topo) {
      const auto& preds = spec.preds[static_cast<size_t>(n)];
      auto& node = *nodes_[static_cast<size_t>(n)];
      if (preds.empty()) {
        tbb::flow::make_edge(*start_, node);
      } else {
        for (int p : preds) tbb::flow::make_edge(*nodes_[static_cast<size_t>(p)], node);
      }
    }
    tsan_release(&kTsanBuilt);
  }

  GraphInstance& g_;
  std::shared_ptr<TbbArena> arena_;
  TraceRecorder* trace_;
  TickInfo tick_;
  std::unique_ptr<tbb::flow::graph> graph_;
  std::unique_ptr<tbb::flow::broadcast_node<tbb::flow::continue_msg>> start_;
  std::vector<std::unique_ptr<tbb::flow::continue_node<tbb::flow::continue_msg>>> nodes_;
  std::atomic<bool> failed_{false};
  // ThreadSanitizer's view of the flow graph's hand-offs (base/happens_before.h): run() to every
  // node, and each node to its successors and back to run(). Nothing outside a TSan build.
  char to_nodes_ = 0;
  std::vector<char> node_done_;
  std::mutex mu_;
  Status error_;
};

}  // namespace

std::unique_ptr<Executor> make_tbb_executor(GraphInstance& graph, std::shared_ptr<TbbArena> arena,
                                            TraceRecorder* trace) {
  return std::make_unique<TbbExecutor>(graph, std::move(arena), trace);
}

}  // namespace mf
