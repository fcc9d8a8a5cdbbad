#pragma once
// A bounded FIFO of samples that is always contiguous (a std::span of it feeds preintegration and wheel lookup
// without a copy) and never allocates after construction: storage for 2x the bound is reserved once, pops only
// advance a head index, and a push into a full storage first moves the live samples to the front (amortised O(1)).
#include <cstddef>
#include <span>
#include <vector>

namespace liwo {

template <class T>
class SampleBuffer {
 public:
  explicit SampleBuffer(std::size_t max_size) : max_(max_size) { data_.reserve(2 * max_size); }

  // Appends s; drops the oldest sample first when max_size are held.
  void push_back(const T& s) {
    if (size() >= max_) ++head_;
    if (data_.size() == data_.capacity()) {  // compact: live samples to the front, within the reserved storage
      data_.erase(data_.begin(), data_.begin() + static_cast<std::ptrdiff_t>(head_));
      head_ = 0;
    }
    data_.push_back(s);
  }
  void pop_front() { ++head_; }
  std::size_t size() const { return data_.size() - head_; }
  bool empty() const { return size() == 0; }
  const T& operator[](std::size_t i) const { return data_[head_ + i]; }
  const T& back() const { return data_.back(); }
  std::span<const T> span() const { return std::span<const T>(data_).subspan(head_); }

 private:
  std::size_t max_;
  std::size_t head_ = 0;
  std::vector<T> data_;
};

}  // namespace liwo
