// floor-forwarding: moved to base/state_dict.h; removed by floor_rename.sh once every include says so.
#pragma once
#include "base/state_dict.h"
