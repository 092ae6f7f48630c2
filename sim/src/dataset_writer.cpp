#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/io/atomic_file.hpp"
#include "cep/io/recording_file.hpp"
#include "cep/sim/dataset.hpp"
#include "cep/sim/twin.hpp"

namespace cep::sim {
namespace {

// Runs every planned recording on `threads` workers and writes its CSV; returns the number of
// events each recorded. Rethrows the first failure as an Error.
std::vector<int> runRecordings(const std::vector<DatasetRecording>& recs, const std::filesystem::path& out,
                               unsigned threads, std::ostream& progress) {
  std::mutex progress_mutex;
  std::atomic<std::size_t> next{0}, done{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::vector<int> recorded(recs.size(), 0);
  auto worker = [&] {
    while (!failed.load()) {
      const std::size_t i = next.fetch_add(1);
      if (i >= recs.size()) return;
      try {
        const auto t0 = std::chrono::steady_clock::now();
        const Scenario& s = recs[i].scenario;
        const Recording rec = runScenario(s);
        io::writeRecordingFile(rec, out / (s.name + ".csv"));
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        recorded[i] = std::stoi(rec.meta("contacts").value_or("0"));
        const std::lock_guard<std::mutex> lock(progress_mutex);
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%.2f", wall);
        progress << ++done << '/' << recs.size() << ' ' << s.name << ": " << recorded[i] << " events (intended "
                 << recs[i].contacts << "), " << buf << " s\n";
      } catch (...) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        if (!failed.exchange(true)) error = std::current_exception();
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  if (error) {
    try {
      std::rethrow_exception(error);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      throw Error(std::string("dataset: ") + e.what());
    }
  }
  return recorded;
}

// manifest.json: name, options, counts per kind and split, and one entry per recording.
DatasetManifest writeManifest(DatasetKind kind, const std::vector<DatasetRecording>& recs,
                              const std::vector<int>& recorded, const DatasetOptions& options,
                              const std::filesystem::path& out) {
  DatasetManifest manifest;
  manifest.name = datasetName(kind);
  nlohmann::ordered_json j;
  j["name"] = manifest.name;
  j["seed"] = options.seed;
  j["duration_scale"] = options.duration_scale;
  j["limit"] = options.limit;
  nlohmann::ordered_json counts = nlohmann::ordered_json::object();
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  std::size_t matching = 0;
  for (std::size_t i = 0; i < recs.size(); ++i) {
    const DatasetRecording& r = recs[i];
    const DatasetEntry e{r.scenario.name + ".csv", r.scenario.kind, r.scenario.task, r.split,
                         r.scenario.reference,     r.contacts,      r.scenario.seed, r.scenario.role};
    manifest.recordings.push_back(e);
    const std::string kind_name(toString(e.kind)), split(toString(e.split));
    // References with task contacts are counted apart: they are not contact recordings of their own.
    const bool task_reference = e.role == kReferenceRole && e.kind != RecordingKind::kFreeAir;
    nlohmann::ordered_json& c = counts[task_reference ? "task_reference" : kind_name];
    if (c.is_null()) {
      c = {{"recordings", 0},
           {"contacts", 0},
           {std::string(toString(Split::kTrain)), 0},
           {std::string(toString(Split::kTest)), 0}};
    }
    c["recordings"] = c["recordings"].get<std::size_t>() + 1;
    c["contacts"] = c["contacts"].get<std::size_t>() + e.contacts;
    c[split] = c[split].get<std::size_t>() + 1;
    if (static_cast<std::size_t>(recorded[i]) == r.contacts) ++matching;
    list.push_back({{"file", e.file},
                    {"kind", kind_name},
                    {"task", e.task},
                    {"group", r.group},
                    {"split", split},
                    {"reference", e.reference},
                    {"role", e.role},
                    {"contacts", e.contacts},
                    {"recorded_events", recorded[i]},
                    {"seed", e.seed},
                    {"duration_s", r.scenario.duration_s},
                    {"description", r.scenario.description}});
  }
  j["counts"] = counts;
  j["recordings_total"] = recs.size();
  j["recorded_events_match"] = matching;
  j["recordings"] = list;
  io::writeFileAtomically(out / "manifest.json", j.dump(2) + "\n", "dataset manifest");
  return manifest;
}

}  // namespace

DatasetManifest buildDataset(DatasetKind kind, const std::filesystem::path& out, const DatasetOptions& options,
                             std::ostream& progress) {
  const std::vector<DatasetRecording> recs = datasetPlan(kind, options);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw Error("dataset: cannot create " + out.string() + ": " + ec.message());
  unsigned threads = options.threads != 0 ? options.threads : std::max(1U, std::thread::hardware_concurrency());
  threads = std::min<unsigned>(threads, static_cast<unsigned>(std::max<std::size_t>(1, recs.size())));
  const std::vector<int> recorded = runRecordings(recs, out, threads, progress);
  return writeManifest(kind, recs, recorded, options, out);
}

}  // namespace cep::sim
