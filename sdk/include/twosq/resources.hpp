// What a run may use of the machine: threads and memory. Every size a user chooses (batch sizes, frame counts,
// eigenpairs, samples) is bounded in its declaration, and where the product of several could still exhaust the
// memory, the stage estimates it before the work starts and refuses with the figure and the budget.
#pragma once
#include <cstdint>
#include <string>

namespace twosq {

/// The most threads any stage runs: 4 × the hardware threads (at least 4). More only oversubscribes the cores,
/// and OpenMP fails on tens of thousands.
int max_threads();

/// The bytes one run may commit: TWOSQ_MEMORY_BUDGET when set (bytes, or with a K, M, G or T suffix), else 80 %
/// of MemAvailable (or of the cgroup's memory limit, whichever is smaller).
std::uint64_t memory_budget();
/// Where memory_budget() comes from, for messages: "80 % of MemAvailable", "TWOSQ_MEMORY_BUDGET", ...
std::string memory_budget_source();
/// "512 B", "3.2 MB", "1.9 GB" (powers of 1000, three significant digits).
/// Throws InputError "<who>: <what> needs about <bytes>; the memory budget is <budget> (<source>)<advice>"
/// when `bytes` exceeds memory_budget().
void check_memory(double bytes, const std::string& who, const std::string& what, const std::string& advice = {});

}  // namespace twosq
