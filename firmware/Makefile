# Builds the Uno firmware from Debian's avr-gcc, avr-libc and arduino-core-avr (no downloads, no
# Arduino IDE), mirroring the core's platform.txt, and the simavr harness used by the tests.
#
#   make                      firmware for the ITV2050 (build/snake_firmware.elf/.hex), prints size
#   make REGULATOR=itv2010    firmware whose clamp and scale match an ITV2010 (build-itv2010/)
#   make TEST_HOOKS=1         simulation-only build with a hang hook (build-test/), for tests
#   make harness              build/fil_harness (needs libsimavr-dev, libelf-dev)
#   make flash PORT=/dev/ttyACM0   upload with avrdude (apt-get install avrdude)
#   make clean

REGULATOR ?= itv2050
ifeq ($(REGULATOR),itv2050)
  FULL_SCALE_KPA ?= 900
  MAX_PRESSURE_KPA ?= 650
  BUILD ?= build
else ifeq ($(REGULATOR),itv2010)
  FULL_SCALE_KPA ?= 100
  MAX_PRESSURE_KPA ?= 100
  BUILD ?= build-itv2010
else
  $(error REGULATOR=$(REGULATOR): allowed itv2050 or itv2010)
endif
BAUD ?= 115200
# TEST_HOOKS=1: a simulation-only build (own directory) that hangs its loop on frame type 0x7E,
# so the tests can show the AVR watchdog resetting the chip. Never flash it.
TEST_HOOKS ?= 0
ifeq ($(TEST_HOOKS),1)
  BUILD := $(BUILD)-test
endif
PORT ?= /dev/ttyACM0
# Fail the build when the image leaves less room than this (percent of flash / RAM used).
MAX_FLASH_PCT ?= 75
MAX_RAM_PCT ?= 50

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
CORE := $(ARDUINO_AVR)/cores/arduino
VARIANT := $(ARDUINO_AVR)/variants/standard
MCU := atmega328p
SKETCH := snake_firmware

CC := avr-gcc
CXX := avr-g++
AR := avr-gcc-ar
DEFS := -mmcu=$(MCU) -DF_CPU=16000000L -DARDUINO=10607 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
        -DDECIMAL_DIG=__DECIMAL_DIG__ -I$(CORE) -I$(VARIANT)
CFLAGS := -c -g -Os -w -std=gnu11 -ffunction-sections -fdata-sections -MMD -flto -fno-fat-lto-objects
CXXFLAGS_CORE := -c -g -Os -w -std=gnu++11 -fpermissive -fno-exceptions -ffunction-sections \
        -fdata-sections -fno-threadsafe-statics -Wno-error=narrowing -MMD -flto
CXXFLAGS_SKETCH := -c -g -Os -Wall -Wextra -std=gnu++11 -fno-exceptions -ffunction-sections \
        -fdata-sections -fno-threadsafe-statics -MMD -flto
SFLAGS := -c -g -x assembler-with-cpp -flto -MMD
LDFLAGS := -w -Os -g -flto -fuse-linker-plugin -Wl,--gc-sections -mmcu=$(MCU)
SKETCH_DEFS := -DSNAKE_BAUD=$(BAUD)UL -DSNAKE_FULL_SCALE_KPA=$(FULL_SCALE_KPA)UL \
        -DSNAKE_MAX_PRESSURE_KPA=$(MAX_PRESSURE_KPA)UL
ifeq ($(TEST_HOOKS),1)
  SKETCH_DEFS += -DSNAKE_TEST_HOOKS
endif

CORE_C := $(wildcard $(CORE)/*.c)
CORE_CPP := $(wildcard $(CORE)/*.cpp)
CORE_S := $(wildcard $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S))

.PHONY: all size harness flash clean
all: $(BUILD)/$(SKETCH).hex size

$(BUILD)/core/%.c.o: $(CORE)/%.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(DEFS) $< -o $@
$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS_CORE) $(DEFS) $< -o $@
$(BUILD)/core/%.S.o: $(CORE)/%.S
	@mkdir -p $(@D)
	$(CC) $(SFLAGS) $(DEFS) $< -o $@
$(BUILD)/core.a: $(CORE_OBJ)
	rm -f $@
	$(AR) rcs $@ $^

# The .ino is compiled as C++ with Arduino.h included, as the IDE does (prototypes are written out).
$(BUILD)/$(SKETCH).ino.o: $(SKETCH)/$(SKETCH).ino $(SKETCH)/config.h Makefile
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS_SKETCH) $(DEFS) $(SKETCH_DEFS) -x c++ -include Arduino.h $< -o $@

$(BUILD)/$(SKETCH).elf: $(BUILD)/$(SKETCH).ino.o $(BUILD)/core.a
	$(CC) $(LDFLAGS) -o $@ $< $(BUILD)/core.a -lm

$(BUILD)/$(SKETCH).hex: $(BUILD)/$(SKETCH).elf
	avr-objcopy -O ihex -R .eeprom $< $@

size: $(BUILD)/$(SKETCH).elf
	@avr-size -C --mcu=$(MCU) $<
	@avr-size -A $< | awk -v mf=$(MAX_FLASH_PCT) -v mr=$(MAX_RAM_PCT) \
	  '$$1==".text"||$$1==".data"{f+=$$2} $$1==".data"||$$1==".bss"||$$1==".noinit"{r+=$$2} \
	   END{pf=100*f/32256; pr=100*r/2048; \
	   printf "flash %d of 32256 bytes (%.1f%%, bootloader excluded), RAM %d of 2048 bytes (%.1f%%) before stack\n", f, pf, r, pr; \
	   if (pf>mf || pr>mr) {print "too big: limits " mf "% flash, " mr "% RAM"; exit 1}}'

HARNESS_CFLAGS := -O2 -Wall -Wextra -std=gnu11 -I/usr/include/simavr -I/usr/include/simavr/parts \
        -I/usr/include/simavr/avr
harness: $(BUILD)/fil_harness
$(BUILD)/fil_harness: harness/fil_harness.c Makefile
	@mkdir -p $(@D)
	gcc $(HARNESS_CFLAGS) $< -o $@ -lsimavrparts -lsimavr -lelf -lpthread -lutil -lm

flash: $(BUILD)/$(SKETCH).hex
	avrdude -p m328p -c arduino -P $(PORT) -b 115200 -D -U flash:w:$<:i

clean:
	rm -rf build build-itv2010 build-test build-itv2010-test

-include $(wildcard $(BUILD)/*.d $(BUILD)/core/*.d)
