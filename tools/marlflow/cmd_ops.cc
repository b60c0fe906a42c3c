// marlflow ops [NAME] [--markdown|--json]: every registered operator and resource. NAME may be an
// entry of a plugin ("qmix.update") or a plugin ("qmix"), which is then loaded from the search
// path first.
#include <iostream>
#include <sstream>

#include "graph/json_util.h"
#include "graph/plugin_loader.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {
namespace {

std::string shape_str(const PortSpec& p) {
  if (p.shape.empty()) return p.type_key.rfind("tensor.", 0) == 0 ? "any" : "-";
  return "[" + join_names(p.shape) + "]";
}

std::string default_str(const ParamSpec& p) {
  return p.default_value ? p.default_value->dump() : "required";
}

std::string md_escape(std::string s) {
  std::string o;
  for (char c : s) {
    if (c == '|')
      o += "\\|";
    else if (c == '\n')
      o += ' ';
    else
      o += c;
  }
  return o;
}

void params_md(std::ostream& os, const std::vector<ParamSpec>& ps) {
  if (ps.empty()) return;
  os << "\n| parameter | type | default | doc |\n|---|---|---|---|\n";
  for (const auto& p : ps)
    os << "| `" << p.name << "` | " << md_escape(describe_param(p)) << " | `"
       << md_escape(default_str(p)) << "` | " << md_escape(p.doc) << " |\n";
}

void op_md(std::ostream& os, const OperatorContract& c) {
  os << "### `" << c.name << "`\n\n" << c.doc << "\n\n";
  os << "Shardable over rows: " << (c.shardable ? "yes" : "no") << "\n";
  if (!c.inputs.empty() || !c.outputs.empty()) {
    os << "\n| port | direction | type | shape | doc |\n|---|---|---|---|---|\n";
    for (const auto& p : c.inputs)
      os << "| `" << p.name << "` | in" << (p.optional ? " (optional)" : "") << " | `" << p.type_key
         << "` | `" << shape_str(p) << "` | " << md_escape(p.doc) << " |\n";
    for (const auto& p : c.outputs)
      os << "| `" << p.name << "` | out | `" << p.type_key << "` | `" << shape_str(p) << "` | "
         << md_escape(p.doc) << " |\n";
  }
  params_md(os, c.params);
  if (!c.resources.empty()) {
    os << "\n| resource slot | type | access | doc |\n|---|---|---|---|\n";
    for (const auto& r : c.resources)
      os << "| `" << r.slot << "` | `" << r.type_key << "` | " << access_name(r.access) << " | "
         << md_escape(r.doc) << " |\n";
  }
  os << "\n";
}

void op_text(std::ostream& os, const OperatorContract& c) {
  os << c.name << (c.shardable ? "  [shardable]" : "") << "\n  " << c.doc << "\n";
  for (const auto& p : c.inputs)
    os << "  in  " << p.name << ": " << p.type_key << " " << shape_str(p)
       << (p.optional ? " (optional)" : "") << "  " << p.doc << "\n";
  for (const auto& p : c.outputs)
    os << "  out " << p.name << ": " << p.type_key << " " << shape_str(p) << "  " << p.doc << "\n";
  for (const auto& p : c.params)
    os << "  param " << p.name << ": " << describe_param(p) << " = " << default_str(p) << "  "
       << p.doc << "\n";
  for (const auto& r : c.resources)
    os << "  uses " << r.slot << ": " << r.type_key << " (" << access_name(r.access) << ")  "
       << r.doc << "\n";
}

void res_text(std::ostream& os, const ResourceContract& c) {
  os << c.type_key << "  [resource]\n  " << c.doc << "\n";
  for (const auto& p : c.params)
    os << "  param " << p.name << ": " << describe_param(p) << " = " << default_str(p) << "  "
       << p.doc << "\n";
  for (const auto& d : c.dependencies)
    os << "  depends " << d.param << ": " << d.capability << "  " << d.doc << "\n";
  for (const auto& id : c.provides) os << "  provides " << id << "\n";
}

// Declared dependencies and capabilities of a resource (docs/schema.md, "Resource dependencies").
void res_deps_md(std::ostream& os, const ResourceContract& c) {
  if (!c.dependencies.empty()) {
    os << "\n| dependency parameter | capability | doc |\n|---|---|---|\n";
    for (const auto& d : c.dependencies)
      os << "| `" << d.param << "` | `" << d.capability << "` | " << md_escape(d.doc) << " |\n";
  }
  if (!c.provides.empty()) {
    std::vector<std::string> ids;
    for (const auto& id : c.provides) ids.push_back("`" + id + "`");
    os << "\nProvides: " << join_names(ids) << "\n";
  }
}

}  // namespace

void add_ops_command(CLI::App& app) {
  auto name = std::make_shared<std::string>();
  auto markdown = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("ops", "list registered operators and resources");
  cmd->add_option("name", *name,
                  "show only this operator or resource, or every entry of this plugin (loaded from "
                  "the search path)");
  cmd->add_flag("--markdown", *markdown, "print docs/operators.md");
  cmd->callback([name, markdown] {
    Registry& reg = registry();
    std::ostringstream os;
    if (!name->empty()) {
      const std::string plugin = name->substr(0, name->find('.'));
      if (!reg.find_operator(*name) && !reg.find_resource(*name) &&
          PluginLoader::global().find(plugin).ok()) {
        auto loaded = PluginLoader::global().load(plugin);
        if (!loaded.ok()) {
          std::cerr << loaded.status().message() << "\n";
          throw Exit{1};
        }
        if (plugin == *name) {  // the whole plugin
          for (const auto& n : reg.resource_names())
            if (n.rfind(plugin + ".", 0) == 0) res_text(os, reg.find_resource(n)->contract);
          for (const auto& n : reg.operator_names())
            if (n.rfind(plugin + ".", 0) == 0) op_text(os, reg.find_operator(n)->contract);
          std::cout << os.str();
          return;
        }
      }
      if (const auto* op = reg.find_operator(*name)) {
        *markdown ? op_md(os, op->contract) : op_text(os, op->contract);
      } else if (const auto* rs = reg.find_resource(*name)) {
        res_text(os, rs->contract);
      } else {
        std::cerr << "unknown operator or resource '" << *name
                  << "' (nearest: " << join_names(reg.nearest_operator_names(*name, 3)) << ")\n";
        throw Exit{1};
      }
      std::cout << os.str();
      return;
    }
    if (*markdown) {
      os << "# Operator reference\n\nGenerated by `marlflow ops --markdown`; do not edit.\n"
         << "Shapes use symbols bound from parameters and resources (see docs/schema.md).\n\n";
      os << "## Resources\n\n";
      for (const auto& n : reg.resource_names()) {
        const auto* r = reg.find_resource(n);
        os << "### `" << n << "`\n\n" << r->contract.doc << "\n";
        params_md(os, r->contract.params);
        res_deps_md(os, r->contract);
        os << "\n";
      }
      os << "## Operators\n\n";
      for (const auto& n : reg.operator_names()) op_md(os, reg.find_operator(n)->contract);
    } else {
      for (const auto& n : reg.resource_names()) res_text(os, reg.find_resource(n)->contract);
      for (const auto& n : reg.operator_names()) op_text(os, reg.find_operator(n)->contract);
    }
    std::cout << os.str();
  });
}

}  // namespace mf::cli
