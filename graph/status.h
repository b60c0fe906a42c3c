// floor-forwarding: moved to base/status.h; removed by floor_rename.sh once every include says so.
#pragma once
#include "base/status.h"
