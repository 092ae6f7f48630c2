#pragma once
/// @file
/// The self-contained HTML report of a trained model: confusion matrices, the CV grid as a
/// heat map, parameter sweep curves, feature rankings. One file, inline CSS and inline SVG,
/// no scripts and no external resources, so it can be stored in the registry, served by the
/// dashboard and opened from disk.

#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace cep::trainer {

/// A confusion matrix: counts[truth][predicted] over `classes` (same order both ways).
struct ConfusionReport {
  std::string title;                               ///< "10-fold CV, random windows"
  std::vector<std::string> classes;                ///< class names, e.g. none, task_contact, ...
  std::vector<std::vector<std::size_t>> counts;    ///< classes.size() x classes.size()
  /// Optional reference diagonal (e.g. the thesis' per-class figures) [%], one per class or empty.
  std::vector<std::optional<double>> reference_diagonal_percent;
  std::string reference_label;                     ///< "thesis (SPEC §8)"
};

/// Accuracy over a (log2 C, log2 gamma) grid: accuracy[i][j] for log2_c[i], log2_gamma[j].
struct GridReport {
  std::string title;                               ///< "grouped 10-fold CV, mean class recall"
  std::vector<double> log2_c;
  std::vector<double> log2_gamma;
  std::vector<std::vector<double>> accuracy;       ///< [0, 1]; NaN = not evaluated
  std::size_t best_c = 0, best_gamma = 0;          ///< indices of the chosen cell (marked)
  std::string metric = "accuracy";                 ///< what the values are, for captions ("mean class recall")
};

/// One parameter sweep: accuracy against a parameter's value (thesis Fig. 3.3).
struct SweepReport {
  std::string parameter;                           ///< "N [samples]", "kappa", "omega_max [Hz]"
  std::vector<double> values;
  std::vector<double> accuracy;                    ///< [0, 1], one per value
  std::optional<double> chosen;                    ///< value used by the model (marked)
  std::string metric = "accuracy";                 ///< what the values are, for the axis label
};

/// A feature ranking (thesis Fig. 3.5, 3.6): the top features with their scores.
struct RankingReport {
  std::string method;                              ///< "MRMR", "ReliefF"
  std::vector<std::pair<std::string, double>> features;  ///< (name, score), best first
};

/// Everything the report shows. Empty sections are left out.
struct ReportInput {
  std::string title;                               ///< "CEP model v3 (tbm)"
  std::vector<std::pair<std::string, std::string>> summary;  ///< key/value table: version, method, created, N, C, gamma, ...
  std::vector<std::pair<std::string, std::string>> dataset;  ///< key/value table: recordings, windows per class, ...
  std::vector<ConfusionReport> confusions;
  std::vector<GridReport> grids;
  std::vector<SweepReport> sweeps;
  std::vector<RankingReport> rankings;
  std::vector<std::string> notes;                  ///< free text paragraphs (caveats, how to reproduce)
};

/// Renders the report as one HTML5 document (UTF-8). Every text is HTML-escaped. Confusion
/// matrices show counts and row percentages with the diagonal highlighted and the reference
/// diagonal next to it; grids are SVG heat maps with a colour scale and the chosen cell marked;
/// sweeps are SVG line charts with axes and ticks; rankings are tables with bars. NaN values are
/// shown as "n/a". Throws InvalidArgument when a confusion matrix is not classes x classes (or
/// its reference diagonal neither empty nor one per class), a grid's accuracy is not
/// log2_c x log2_gamma, or a sweep has not one accuracy per value.
std::string renderReportHtml(const ReportInput& input);

/// Escapes &, <, >, ", ' for HTML text and attribute values.
std::string escapeHtml(const std::string& text);

}  // namespace cep::trainer
