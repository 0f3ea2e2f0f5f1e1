# MagHand bracket firmware: the portable core (src/), host unit tests against register-level
# sensor models on a simulated I2C bus (tests/), and a Cortex-M4 build of the core.
#   make test     host tests with AddressSanitizer and UBSan (gcc)
#   make cross    the core for Cortex-M4 (Debian's gcc-arm-none-eabi), -Wall -Wextra -Werror
#   make vectors  regenerate vectors/protocol-v1.json (the Python suite decodes it)
CC       ?= cc
ARM_CC   ?= arm-none-eabi-gcc
ARM_AR   ?= arm-none-eabi-ar
ARM_SIZE ?= arm-none-eabi-size
BUILD    := build
CORE     := $(wildcard src/*.c)
SIM      := tests/sim_bus.c tests/sim_parts.c tests/fixture.c
TESTS    := $(filter-out $(SIM) tests/vector_tool.c,$(wildcard tests/*.c))
WARN     := -Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion -std=c11
SAN      := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
HOST     := $(WARN) -O1 -g $(SAN) -Isrc -Itests
ARM      := $(WARN) -Os -ffreestanding -mcpu=cortex-m4 -mthumb -mfloat-abi=hard \
            -mfpu=fpv4-sp-d16 -ffunction-sections -fdata-sections -Isrc

.PHONY: test cross vectors vector-tool clean

test: $(BUILD)/host_tests $(BUILD)/vector_tool
	$(BUILD)/host_tests
	$(BUILD)/vector_tool --golden | cmp - vectors/protocol-v1.json \
	    || { echo "vectors/protocol-v1.json is stale: run make -C firmware vectors"; exit 1; }

$(BUILD)/host_tests: $(CORE) $(SIM) $(TESTS) $(wildcard src/*.h tests/*.h) | $(BUILD)
	$(CC) $(HOST) -o $@ $(CORE) $(SIM) $(TESTS) -lm

vector-tool: $(BUILD)/vector_tool

$(BUILD)/vector_tool: $(CORE) $(SIM) tests/vector_tool.c $(wildcard src/*.h tests/*.h) | $(BUILD)
	$(CC) $(WARN) -O1 -g -Isrc -Itests -o $@ $(CORE) $(SIM) tests/vector_tool.c -lm

vectors: $(BUILD)/vector_tool
	$(BUILD)/vector_tool --golden > vectors/protocol-v1.json

cross: $(CORE) $(wildcard src/*.h) | $(BUILD)/arm
	for f in $(CORE); do \
	    $(ARM_CC) $(ARM) -c $$f -o $(BUILD)/arm/$$(basename $$f .c).o || exit 1; done
	$(ARM_AR) rcs $(BUILD)/arm/libmaghand_core.a $(BUILD)/arm/*.o
	$(ARM_SIZE) -t $(BUILD)/arm/libmaghand_core.a | tail -1  # text data bss: flash and RAM of the core

$(BUILD) $(BUILD)/arm:
	mkdir -p $@

clean:
	rm -rf $(BUILD)
