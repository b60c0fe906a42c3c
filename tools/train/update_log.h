// UpdateLog: what the update graphs of a training session report — every value of every metrics
// output of their nodes (losses, gradient norms, entropy, clip fractions, ...) — as the columns
// and rows of losses.csv (docs/cli.md, "Run directory"). It only reads node outputs after a
// schedule episode: no computation, no random stream is touched.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tools/train/train_session.h"

namespace mf::train {

class UpdateLog {
 public:
  // The columns of `session`'s update graphs (TrainSession::update_graph), from the metric
  // records their operators named when they were opened: graph order, then node order, then
  // port order, then the record's order. A column is "<node id>.<field>", or
  // "<node id>.<port>.<field>" for a node with more than one metrics output; a name already
  // taken (the same node id in two update graphs) gets "<graph>." in front.
  explicit UpdateLog(const TrainSession& session);

  // Without columns (no update graph, or none with a metrics output, e.g. the random and oracle
  // reference pipelines) a run writes no losses.csv.
  bool empty() const { return columns_.empty(); }
  // The value columns ("episode" is not among them).
  const std::vector<std::string>& columns() const { return columns_; }
  // Whether schedule episode `episode` runs a graph that fills a column (then a row follows it).
  bool has_row(int64_t episode) const;
  // After a hot swap: the columns stay; each is found again by name in the swapped operators'
  // records (one no longer filled is left empty from then on).
  void rebind(const TrainSession& session);
  // After schedule episode `episode` ran: values[c] the value of column c, present[c] 0 when its
  // graph did not run in that episode or no record fills it. Sizes the vectors once; no
  // allocation after the first call.
  void read(const TrainSession& session, int64_t episode, std::vector<double>& values,
            std::vector<uint8_t>& present) const;

 private:
  struct Field {
    int graph = -1;
    int node = -1;
    int port = -1;
    std::string field;
    int index = -1;  // in the node's record; -1 when no record fills it
  };
  bool runs(int graph, int64_t episode) const;

  std::vector<std::string> columns_;
  std::vector<Field> fields_;
  // Per graph: runs every episode, and the K of the every-K entries it is in.
  std::vector<uint8_t> every_episode_;
  std::vector<std::vector<int64_t>> every_k_;
};

}  // namespace mf::train
