// placeholder, replaced by the dataset reader
#pragma once
