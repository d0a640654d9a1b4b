// Scratch storage for the kernel bodies (.inc), with internal linkage. The instruction-set
// builds of one body must not share out-of-line code: a std::vector<float> member that the
// compiler does not inline is a weak symbol, the linker keeps one copy of it, and that copy may
// be the AVX2 one, which a CPU without AVX2 cannot run. Nothing here is a std template.
#ifndef AR_KERNELS_BUFFER_INC
#define AR_KERNELS_BUFFER_INC

#include <cstddef>
#include <cstdlib>
#include <new>

namespace {

template <typename T>
class Buffer {
 public:
  Buffer() = default;
  explicit Buffer(size_t n) { reserve(n); }
  ~Buffer() { std::free(data_); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  /// At least n elements, uninitialised; earlier contents are not kept.
  void reserve(size_t n) {
    if (n <= capacity_) return;
    std::free(data_);
    data_ = static_cast<T*>(std::malloc((n == 0 ? 1 : n) * sizeof(T)));
    if (data_ == nullptr) throw std::bad_alloc();
    capacity_ = n;
  }
  T* data() { return data_; }
  T& operator[](size_t i) { return data_[i]; }

 private:
  T* data_ = nullptr;
  size_t capacity_ = 0;
};

}  // namespace

#endif  // AR_KERNELS_BUFFER_INC
