#include "common/util/huge_page_arena.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "gtest/gtest.h"

namespace taaco {
namespace {

// The smaps entry of the mapping holding `address`; its VmFlags carry "hg"
// once the range is advised for huge pages.
std::string SmapsEntryOf(const void* address) {
  std::ifstream smaps("/proc/self/smaps");
  std::string line, entry;
  bool inside = false;
  const uintptr_t target = reinterpret_cast<uintptr_t>(address);
  while (std::getline(smaps, line)) {
    uintptr_t start = 0, end = 0;
    char dash = 0;
    std::istringstream header(line);
    if (header >> std::hex >> start >> dash >> end && dash == '-' &&
        line.find(':') > line.find(' ')) {
      if (inside) return entry;
      inside = target >= start && target < end;
      entry.clear();
    }
    if (inside) entry += line + "\n";
  }
  return entry;
}

TEST(HugePageArenaTest, BlocksAreAlignedDisjointAndReusedBySize) {
  HugePageArena arena;
  std::set<uintptr_t> starts;
  std::vector<void*> blocks;
  for (int i = 0; i < 20; ++i) {
    void* block = arena.Allocate(380000);
    ASSERT_NE(block, nullptr);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(block) % HugePageArena::kGranule, 0u);
    std::memset(block, i, 380000);  // writable, and no overlap (below)
    starts.insert(reinterpret_cast<uintptr_t>(block));
    blocks.push_back(block);
  }
  EXPECT_EQ(starts.size(), 20u);
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(static_cast<unsigned char*>(blocks[i])[379999], i);
  }
  // 5 blocks of 380,000 bytes (rounded to 380,928) fit a 2 MiB region.
  EXPECT_EQ(arena.mapped_bytes(), 4 * HugePageArena::kRegionBytes);
  arena.Free(blocks[7], 380000);
  EXPECT_EQ(arena.Allocate(379000), blocks[7]);  // same rounded size
  EXPECT_NE(arena.Allocate(100), blocks[7]);
  EXPECT_EQ(arena.mapped_bytes(), 4 * HugePageArena::kRegionBytes);
}

TEST(HugePageArenaTest, LargeBlocksGetTheirOwnRegions) {
  HugePageArena arena;
  void* big = arena.Allocate(5 << 20);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(big) % HugePageArena::kRegionBytes, 0u);
  EXPECT_EQ(arena.mapped_bytes(), 3 * HugePageArena::kRegionBytes);
  std::memset(big, 1, 5 << 20);
}

TEST(HugePageArenaTest, RegionsAreAdvisedForHugePagesWhereTheKernelAllows) {
  std::ifstream mode("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string modes;
  std::getline(mode, modes);
  HugePageArena arena;
  void* block = arena.Allocate(1 << 20);
  std::memset(block, 1, 1 << 20);
  const std::string entry = SmapsEntryOf(block);
  ASSERT_FALSE(entry.empty());
  const size_t flags = entry.find("VmFlags:");
  ASSERT_NE(flags, std::string::npos) << entry;
  const std::string vm_flags = entry.substr(flags) + " ";
  if (modes.find("[never]") == std::string::npos) {
    EXPECT_NE(vm_flags.find(" hg "), std::string::npos) << entry;
  }
}

TEST(HugePageArrayTest, ZeroInitializedMovableAndReturnedOnDestruction) {
  void* first = nullptr;
  {
    HugePageArray<uint16_t> array(1000);
    for (size_t i = 0; i < array.size(); ++i) ASSERT_EQ(array[i], 0);
    array[3] = 7;
    HugePageArray<uint16_t> moved(std::move(array));
    EXPECT_EQ(array.data(), nullptr);
    EXPECT_EQ(moved[3], 7);
    first = moved.data();
  }
  HugePageArray<uint16_t> again(1000);
  EXPECT_EQ(again.data(), first);  // the freed block, reused
  EXPECT_EQ(again[3], 0);
}

}  // namespace
}  // namespace taaco
