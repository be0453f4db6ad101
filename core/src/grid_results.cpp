// The tables and the plot of a grid: results.csv, results.md, plot.png; and each run's status.json.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "twosq/core/grid.hpp"
#include "twosq/core/node_cache.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"

extern char** environ;

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

std::string number(double v, int digits) {
  if (std::isnan(v)) return "nan";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*g", digits, v);
  return buffer;
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) out.append(c == '"' ? "\"\"" : std::string(1, c));
  return out.append("\"");
}

std::string md_cell(const std::string& text) {
  std::string out;
  for (char c : text) out.append(c == '|' ? "\\|" : c == '\n' ? " " : std::string(1, c));
  return out;
}

/// The figure columns: the grid's report list, else every figure any run has, sorted.
std::vector<std::string> figure_columns(const std::vector<RunOutcome>& outcomes) {
  std::set<std::string> all;
  for (const auto& o : outcomes)
    for (const auto& [name, v] : o.figures) all.insert(name);
  return {all.begin(), all.end()};
}

/// Figures where larger is better (accuracy curves, coverage); every other figure is an error or a spread.
bool higher_is_better(const std::string& column) {
  return column.find("accuracy") != std::string::npos || column.find("coverage") != std::string::npos;
}

struct Summary {
  double mean = NAN, std = NAN;
  std::size_t n = 0;
};

/// Per cell (in order of first appearance): the runs' indices.
std::vector<std::pair<std::string, std::vector<std::size_t>>> by_cell(const std::vector<GridRun>& runs) {
  std::vector<std::pair<std::string, std::vector<std::size_t>>> cells;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (cells.empty() || cells.back().first != runs[i].cell) cells.push_back({runs[i].cell, {}});
    cells.back().second.push_back(i);
  }
  return cells;
}

Summary summarise(const std::vector<std::size_t>& members, const std::vector<RunOutcome>& outcomes,
                  const std::string& column) {
  std::vector<double> values;
  for (std::size_t i : members)
    if (const auto it = outcomes[i].figures.find(column); outcomes[i].status == "ok" && it != outcomes[i].figures.end())
      values.push_back(it->second);
  Summary s;
  s.n = values.size();
  if (values.empty()) return s;
  double sum = 0;
  for (double v : values) sum += v;
  s.mean = sum / double(values.size());
  double sq = 0;
  for (double v : values) sq += (v - s.mean) * (v - s.mean);
  s.std = values.size() > 1 ? std::sqrt(sq / double(values.size() - 1)) : 0;
  return s;
}

std::string gnuplot_text(const std::string& text) {
  std::string out;
  for (char c : text) out.append(c == '"' ? "\\\"" : c == '\\' ? "\\\\" : std::string(1, c));
  return out;
}

}  // namespace

std::string find_program(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (std::size_t start = 0; start <= dirs.size();) {
    const auto colon = dirs.find(':', start);
    const std::string dir = dirs.substr(start, colon == std::string::npos ? std::string::npos : colon - start);
    const fs::path candidate = fs::path(dir) / name;
    if (!dir.empty() && is_regular(candidate) && ::access(candidate.c_str(), X_OK) == 0) return candidate.string();
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  return "";
}

std::string run_config_hash(const std::string& resolved) {
  std::uint64_t h = kFnv1aOffset;
  std::size_t start = 0;
  bool in_run = false;
  while (start < resolved.size()) {
    auto end = resolved.find('\n', start);
    if (end == std::string::npos) end = resolved.size();
    const std::string line = resolved.substr(start, end - start);
    start = end + 1;
    if (!line.empty() && line[0] != ' ') in_run = line.rfind("run:", 0) == 0;
    if (in_run && line.find("threads:") != std::string::npos) continue;
    h = fnv1a(line.data(), line.size(), h);
    h = fnv1a("\n", 1, h);
  }
  char out[17];
  std::snprintf(out, sizeof out, "%016llx", static_cast<unsigned long long>(h));
  return out;
}

void write_outcome(const fs::path& run_dir, const std::string& config_hash, const std::string& status,
                   const std::string& error) {
  nlohmann::json j = {{"status", status}, {"config", config_hash}};
  if (!error.empty()) j["error"] = error;
  fs::create_directories(run_dir);
  write_file_atomically(run_dir / "status.json", j.dump(2) + "\n");
}

RunOutcome read_outcome(const fs::path& out, const GridRun& run, const std::string& config_hash) {
  RunOutcome o;
  const fs::path dir = out / run.dir;
  if (!is_regular(dir / "status.json")) return o;
  try {
    const auto status = nlohmann::json::parse(read_whole_file(dir / "status.json", "run status", 1 << 20));
    if (status.at("config").get<std::string>() != config_hash) return o;
    o.status = status.at("status").get<std::string>();
    if (status.contains("error")) o.error = status["error"].get<std::string>();
    if (o.status != "ok") return o;
    const auto metrics = nlohmann::json::parse(read_whole_file(dir / "metrics.json", "run metrics", 1 << 26));
    for (const auto& [id, node] : metrics.at("nodes").items())
      if (node.value("stage", "") == "metric")
        for (const auto& [name, value] : node.at("metrics").items())
          if (value.is_number()) o.figures[id + "." + name] = value.get<double>();
  } catch (const std::exception& e) {  // a torn or foreign file: the run is redone
    return RunOutcome{};
  }
  return o;
}

void write_results(const Grid& grid, const std::vector<GridRun>& runs, const std::vector<RunOutcome>& outcomes,
                   const fs::path& out) {
  const std::vector<std::string> columns = grid.columns();
  const std::vector<std::string> figures = figure_columns(outcomes);
  std::string csv = "cell,case";
  for (const auto& c : columns) csv.append(",").append(csv_field(c));
  csv.append(",status,error");
  for (const auto& f : figures) csv.append(",").append(csv_field(f));
  csv.append("\n");
  for (std::size_t i = 0; i < runs.size(); ++i) {
    csv.append(runs[i].cell).append(",").append(csv_field(runs[i].case_id));
    for (const auto& v : runs[i].values) csv.append(",").append(csv_field(v));
    csv.append(",").append(outcomes[i].status).append(",").append(csv_field(outcomes[i].error));
    for (const auto& f : figures) {
      const auto it = outcomes[i].figures.find(f);
      csv.append(",").append(it == outcomes[i].figures.end() ? "" : number(it->second, 9));
    }
    csv.append("\n");
  }
  write_file_atomically(out / "results.csv", csv);

  // results.md: one row per cell, mean ± std over its cases.
  std::vector<std::string> shown = grid.report.empty() ? figures : grid.report;
  const auto cells = by_cell(runs);
  std::vector<std::vector<Summary>> table(cells.size(), std::vector<Summary>(shown.size()));
  for (std::size_t c = 0; c < cells.size(); ++c)
    for (std::size_t f = 0; f < shown.size(); ++f) table[c][f] = summarise(cells[c].second, outcomes, shown[f]);
  std::size_t ok = 0;
  for (const auto& o : outcomes) ok += o.status == "ok";
  const std::size_t cases = grid.dataset ? grid.dataset->cases.size() : 1;
  std::string md = "# " + grid.file.filename().string() + "\n\n";
  md.append(std::to_string(cells.size()))
      .append(cells.size() == 1 ? " cell" : " cells")
      .append(grid.dataset ? " × " + std::to_string(cases) + (cases == 1 ? " case" : " cases") : std::string())
      .append(": ")
      .append(std::to_string(ok) + " of " + std::to_string(runs.size()) + " runs succeeded. ")
      .append(cases > 1 ? "Mean ± standard deviation over the cases; " : "")
      .append("best per column in bold (lower is better, except accuracy and coverage).\n\n");
  md.append("| cell |");
  for (const auto& c : columns) md.append(" ").append(md_cell(c)).append(" |");
  for (const auto& f : shown) md.append(" ").append(md_cell(f)).append(" |");
  md.append("\n|---|");
  for (std::size_t i = 0; i < columns.size(); ++i) md.append("---|");
  for (std::size_t i = 0; i < shown.size(); ++i) md.append("---:|");
  md.append("\n");
  std::vector<std::size_t> best(shown.size(), std::size_t(-1));
  for (std::size_t f = 0; f < shown.size(); ++f)
    for (std::size_t c = 0; c < cells.size(); ++c) {
      if (table[c][f].n == 0 || std::isnan(table[c][f].mean)) continue;
      if (best[f] == std::size_t(-1) || (higher_is_better(shown[f]) ? table[c][f].mean > table[best[f]][f].mean
                                                                    : table[c][f].mean < table[best[f]][f].mean))
        best[f] = c;
    }
  for (std::size_t c = 0; c < cells.size(); ++c) {
    const GridRun& first = runs[cells[c].second.front()];
    md.append("| ").append(cells[c].first).append(" |");
    for (const auto& v : first.values) md.append(" ").append(md_cell(v)).append(" |");
    for (std::size_t f = 0; f < shown.size(); ++f) {
      const Summary& s = table[c][f];
      std::string text = s.n == 0 ? "–" : number(s.mean, 3);
      if (s.n > 1) text.append(" ± ").append(number(s.std, 2));
      if (s.n > 0 && best[f] == c) text = "**" + text + "**";
      if (s.n > 0 && s.n < cells[c].second.size())
        text.append(" (" + std::to_string(s.n) + "/" + std::to_string(cells[c].second.size()) + ")");
      md.append(" ").append(text).append(" |");
    }
    md.append("\n");
  }
  std::vector<std::string> problems;
  for (std::size_t i = 0; i < runs.size(); ++i)
    if (outcomes[i].status != "ok")
      problems.push_back("- " + runs[i].id + ": " + outcomes[i].status +
                         (outcomes[i].error.empty() ? std::string() : " — " + md_cell(outcomes[i].error)));
  if (!problems.empty()) {
    md.append("\nRuns without figures:\n\n");
    for (const auto& p : problems) md.append(p).append("\n");
  }
  write_file_atomically(out / "results.md", md);
}

std::string write_plot(const Grid& grid, const std::vector<GridRun>& runs, const std::vector<RunOutcome>& outcomes,
                       const fs::path& out) {
  const std::string gnuplot = find_program("gnuplot");
  if (gnuplot.empty()) return "gnuplot is not on PATH (scripts/install-deps installs gnuplot-nox)";
  std::vector<std::string> shown = grid.report.empty() ? figure_columns(outcomes) : grid.report;
  if (shown.size() > 6) shown.resize(6);
  const auto cells = by_cell(runs);
  // Colour groups: the first swept column's values, in order of appearance.
  std::vector<std::string> groups;
  std::vector<std::size_t> group_of(cells.size());
  for (std::size_t c = 0; c < cells.size(); ++c) {
    const std::string& v = runs[cells[c].second.front()].values.front();
    auto it = std::find(groups.begin(), groups.end(), v);
    if (it == groups.end()) it = groups.insert(groups.end(), v);
    group_of[c] = std::size_t(it - groups.begin());
  }
  std::string data;
  std::size_t panels = 0;
  std::vector<std::string> titles;
  for (const auto& f : shown) {
    std::string block;
    bool any = false;
    for (std::size_t c = 0; c < cells.size(); ++c) {
      const Summary s = summarise(cells[c].second, outcomes, f);
      const auto& values = runs[cells[c].second.front()].values;
      std::string tick = cells[c].first;
      for (std::size_t v = 1; v < values.size(); ++v) tick.append(v == 1 ? ": " : ", ").append(values[v]);
      block.append(std::to_string(c)).append(" \"").append(gnuplot_text(tick)).append("\" ");
      block.append(s.n ? number(s.mean, 9) : "NaN").append(" ").append(s.n ? number(s.std, 9) : "0");
      block.append(" ").append(std::to_string(group_of[c] + 1)).append("\n");
      any = any || s.n > 0;
    }
    if (!any) continue;
    data.append(block).append("\n\n");
    titles.push_back(f);
    ++panels;
  }
  if (panels == 0) return "no run has figures to plot";
  const int columns_per_row = panels > 3 ? 3 : int(panels);
  const int rows = int((panels + 2) / 3);
  std::string script = "set terminal pngcairo size " + std::to_string(520 * columns_per_row) + "," +
                       std::to_string(420 * rows) + " font 'sans,10'\n";
  const fs::path png = out / "plot.png", partial = out / ".plot.png.partial", dat = out / ".plot.dat";
  write_file_atomically(dat, data);
  script.append("set termoption noenhanced\nset output '" + partial.string() + "'\n");
  script.append("set multiplot layout " + std::to_string(rows) + "," + std::to_string(columns_per_row) + " title \"" +
                gnuplot_text(grid.file.filename().string()) + " (mean ± std over cases)\"\n");
  script.append("set style fill solid 0.7 border -1\nset boxwidth 0.8\nset xtics rotate by -40 left noenhanced\n");
  script.append("set key outside top center horizontal noenhanced\nset grid ytics\nset yrange [0:*]\nset bars 2\n");
  script.append("set offsets 0.5, 0.5, 0, 0\n");
  for (std::size_t p = 0; p < panels; ++p) {
    script.append("set title \"" + gnuplot_text(titles[p]) + "\" noenhanced\n");
    script.append("plot '" + dat.string() + "' index " + std::to_string(p) +
                  " using 1:3:4:5:xtic(2) with boxerrorbars lc variable notitle");
    for (std::size_t g = 0; g < groups.size() && groups.size() > 1; ++g)
      script.append(", NaN with boxes lc " + std::to_string(g + 1) + " title \"" +
                    gnuplot_text(grid.columns().front() + " = " + groups[g]) + "\"");
    script.append("\n");
  }
  script.append("unset multiplot\nset output\n");
  const fs::path script_file = out / ".plot.gp";
  write_file_atomically(script_file, script);
  pid_t pid = 0;
  std::vector<std::string> args = {gnuplot, script_file.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  const fs::path log = out / ".plot.log";
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  const int spawned = posix_spawn(&pid, gnuplot.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  std::error_code ec;
  if (spawned != 0) return "gnuplot could not be started";
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  std::string why;
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || !is_regular(partial)) {
    why = "gnuplot failed (see " + log.string() + ")";
    fs::remove(partial, ec);
    return why;
  }
  fs::rename(partial, png, ec);
  if (ec) return "cannot rename the plot into place: " + ec.message();
  fs::remove(dat, ec);
  fs::remove(script_file, ec);
  fs::remove(log, ec);
  return "";
}

}  // namespace twosq::core
