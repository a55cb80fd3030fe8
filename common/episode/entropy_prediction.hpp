// What the filter expects to know after one decision of each sensing action, for the greedy
// uncertainty-reduction baseline: the object the action points the head at, if the head can bring
// it into view, seen once where the current estimate expects it (the noise-free expected
// measurement), applied to a copy of the filter. Actions that show nothing leave the entropies as
// they are. Motion during the decision is the same for every action and is left out.
#pragma once

#include "estimation/filter.hpp"
#include "policy/sensing_policy.hpp"
#include "sim/world.hpp"

namespace activesense {

EntropyPredictions predict_entropies(const BallPoseFilter& filter, const Entropies& now,
                                     const FieldGeometry& field, const WorldParams& world,
                                     Rng& rng);

}  // namespace activesense
