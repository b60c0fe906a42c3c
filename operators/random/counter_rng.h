// floor-forwarding: moved to base/counter_rng.h; removed by floor_rename.sh once every include says so.
#pragma once
#include "base/counter_rng.h"
