// srslam: parse the command line, run one subcommand, turn every input error into one line
// on stderr and a non-zero exit.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "apps/commands/commands.hpp"
#include "apps/pipeline/stop_request.hpp"
#include "common/error.hpp"
#include "common/numeric_runtime.hpp"

namespace {

// CLI11 checks required options before unexpected arguments, so "srslam bogus" would say "A
// subcommand is required" and "simulate --bogus" "--scenario is required". Name the stray
// argument instead, and keep the message on one line.
std::string parse_error_text(const CLI::App& app, const CLI::ParseError& e) {
  std::string text = e.what();
  const std::vector<std::string> stray = app.remaining(true);
  if (!stray.empty()) {
    const std::string& arg = stray.front();
    const std::vector<CLI::App*> chosen = app.get_subcommands();
    if (chosen.empty() && !arg.empty() && arg[0] != '-') {
      std::string known;
      for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
        known += (known.empty() ? "" : ", ") + sub->get_name();
      text = "unknown subcommand '" + arg + "' (known: " + known + ")";
    } else {
      text = (chosen.empty() ? "" : chosen.front()->get_name() + ": ") +
             (arg.rfind("-", 0) == 0 ? "unknown option '" : "unexpected argument '") + arg + "'";
    }
  }
  for (char& c : text)
    if (c == '\n' || c == '\r') c = ' ';
  return text;
}

}  // namespace

int main(int argc, char** argv) {
  srslam::configure_numeric_runtime();
  CLI::App app{"srslam: hierarchical submap monocular SLAM with a square-root UKF"};
  app.require_subcommand(1);
  srslam::add_simulate_command(app);
  srslam::add_eval_command(app);
  srslam::add_bench_command(app);
  srslam::add_nees_command(app);
  srslam::add_run_command(app);
  srslam::add_refine_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);  // --help
    std::fprintf(stderr, "srslam: error: %s (see --help)\n", parse_error_text(app, e).c_str());
    return e.get_exit_code();
  } catch (const srslam::RunInterrupted& e) {
    std::fprintf(stderr, "srslam: %s\n", e.what());
    return 128 + e.signal();
  } catch (const srslam::InputError& e) {
    std::fprintf(stderr, "srslam: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "srslam: internal error: %s\n", e.what());
    return 3;
  }
  return 0;
}
