// Runs a function on an Engine's tick thread (at the next tick boundary) and waits for its
// result: how the service tests look at or drive the World between ticks.
#pragma once

#include <gtest/gtest.h>

#include <future>
#include <memory>
#include <type_traits>

#include "service/engine.h"

namespace posecast::test {

template <class Fn>
auto on_tick_thread(service::Engine& engine, Fn fn) {
  using R = decltype(fn(engine));
  auto p = std::make_shared<std::promise<R>>();
  service::Engine* e = &engine;
  EXPECT_TRUE(e->post([p, fn, e] {
    if constexpr (std::is_void_v<R>) {
      fn(*e);
      p->set_value();
    } else {
      p->set_value(fn(*e));
    }
  }));
  return p->get_future().get();
}

}  // namespace posecast::test
