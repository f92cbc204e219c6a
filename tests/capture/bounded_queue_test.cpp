// BoundedQueue: drop-oldest hand-back, timeouts, close, and a 2-producer/1-consumer stress run
// in which every element is either received or handed back as dropped, in producer order.
#include "fingertrack/capture/bounded_queue.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <thread>
#include <vector>

namespace fingertrack {
namespace {

TEST(BoundedQueue, FullQueueHandsBackTheOldestAndKeepsOrder) {
  BoundedQueue<int> queue(3);
  EXPECT_FALSE(queue.push(1));
  EXPECT_FALSE(queue.push(2));
  EXPECT_FALSE(queue.push(3));
  const auto dropped = queue.push(4);
  ASSERT_TRUE(dropped);
  EXPECT_EQ(*dropped, 1);
  EXPECT_EQ(queue.dropped(), 1);
  EXPECT_EQ(queue.size(), 3u);
  EXPECT_EQ(queue.pop(0), 2);
  EXPECT_EQ(queue.pop(0), 3);
  EXPECT_EQ(queue.pop(0), 4);
  EXPECT_FALSE(queue.tryPop());
}

TEST(BoundedQueue, PopTimesOutEmpty) {
  BoundedQueue<int> queue(2);
  EXPECT_FALSE(queue.pop(1'000'000));
  EXPECT_FALSE(queue.pop(-5));
}

TEST(BoundedQueue, CloseWakesAWaitingConsumerAndRefusesPushes) {
  BoundedQueue<int> queue(2);
  std::optional<int> got = 7;
  // An hour: only close() can end this wait in a test that passes.
  std::thread consumer([&] { got = queue.pop(3'600'000'000'000); });
  queue.close();
  consumer.join();
  EXPECT_FALSE(got);
  const auto refused = queue.push(5);
  ASSERT_TRUE(refused);
  EXPECT_EQ(*refused, 5);
  EXPECT_EQ(queue.pushed(), 0);
}

TEST(BoundedQueue, ClosedQueueStillDrains) {
  BoundedQueue<int> queue(4);
  queue.push(1);
  queue.push(2);
  queue.close();
  EXPECT_EQ(queue.pop(3'600'000'000'000), 1);
  EXPECT_EQ(queue.pop(3'600'000'000'000), 2);
  EXPECT_FALSE(queue.pop(3'600'000'000'000));
}

TEST(BoundedQueue, MoveOnlyElements) {
  BoundedQueue<std::unique_ptr<int>> queue(1);
  queue.push(std::make_unique<int>(1));
  auto dropped = queue.push(std::make_unique<int>(2));
  ASSERT_TRUE(dropped && *dropped);
  EXPECT_EQ(**dropped, 1);
  auto popped = queue.pop(0);
  ASSERT_TRUE(popped && *popped);
  EXPECT_EQ(**popped, 2);
}

struct Item {
  int producer = 0;
  int sequence = 0;
};

TEST(BoundedQueue, TwoProducersOneConsumerLoseOnlyCountedDropsAndKeepOrder) {
  constexpr int kPerProducer = 200'000;
  BoundedQueue<Item> queue(8);
  std::vector<std::vector<int>> handed_back(2);
  std::vector<std::thread> producers;
  for (int p = 0; p < 2; ++p) {
    producers.emplace_back([&, p] {
      for (int i = 0; i < kPerProducer; ++i) {
        if (auto dropped = queue.push(Item{p, i})) handed_back[static_cast<size_t>(p)].push_back(dropped->sequence + dropped->producer * kPerProducer);
      }
    });
  }
  std::vector<std::vector<int>> received(2);
  std::thread consumer([&] {
    while (auto item = queue.pop(3'600'000'000'000)) {
      received[static_cast<size_t>(item->producer)].push_back(item->sequence);
    }
  });
  for (auto& producer : producers) producer.join();
  queue.close();
  consumer.join();

  // Each element exactly once: either received or handed back as the dropped oldest.
  std::vector<int> seen(2 * kPerProducer, 0);
  for (int p = 0; p < 2; ++p) {
    int previous = -1;
    for (int sequence : received[static_cast<size_t>(p)]) {
      EXPECT_GT(sequence, previous) << "producer " << p << " out of order";
      previous = sequence;
      ++seen[static_cast<size_t>(p * kPerProducer + sequence)];
    }
  }
  std::int64_t dropped_total = 0;
  for (const auto& list : handed_back) {
    for (int key : list) ++seen[static_cast<size_t>(key)];
    dropped_total += static_cast<std::int64_t>(list.size());
  }
  for (size_t k = 0; k < seen.size(); ++k) ASSERT_EQ(seen[k], 1) << "element " << k;
  EXPECT_EQ(queue.dropped(), dropped_total);
  EXPECT_EQ(queue.pushed(), 2 * kPerProducer);
}

}  // namespace
}  // namespace fingertrack
