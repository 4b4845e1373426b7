// Build-time configuration of the snake valve firmware: pins, rates and limits.
// Every value here is documented in firmware/PROTOCOL.md and config/hardware_*.yaml; change them
// together. Values marked "-D" can be overridden from the Makefile (e.g. make REGULATOR=itv2010).
#ifndef SNAKE_CONFIG_H
#define SNAKE_CONFIG_H

#include <stdint.h>

#define FW_VERSION_MAJOR 2
#define FW_VERSION_MINOR 0
#define FW_VERSION_PATCH 0
#define PROTOCOL_VERSION 2

#ifndef SNAKE_BAUD              // -D: serial baud rate (USB CDC on the Uno's 16U2)
#define SNAKE_BAUD 115200UL
#endif

// Valves: valve k (contract order, k = 2*(segment-1) + side) is on Arduino pin D(2+k), i.e. PD(2+k).
// All six sit on PORTD so one register write changes them together: no transient mix of an old
// and a new pattern. D0/D1 are the UART.
//   k:    0 tail_left  1 tail_right  2 middle_left  3 middle_right  4 head_left  5 head_right
//   pin:  D2           D3            D4             D5              D6           D7
#define VALVE_FIRST_BIT 2
#define VALVE_MASK (0x3Fu << VALVE_FIRST_BIT)

// Regulators: segment s-1 on a 490 Hz phase-correct PWM pin, RC-filtered and amplified x2 to 0-10 V.
//   0 tail D9 (OC1A)   1 middle D10 (OC1B)   2 head D11 (OC2A)
// The pins are fixed by the timer registers set_outputs() writes (OCR1A, OCR1B, OCR2A); this
// table documents them and a test checks it against config/hardware_*.yaml.
static const uint8_t REGULATOR_PINS[3] = {9, 10, 11};

// Regulator monitor outputs (1-5 V for 0..full scale), wired directly to A0 tail, A1 middle,
// A2 head (WIRING.md); read with the AVCC (5 V) reference, 10 bits, one channel after another.
static const uint8_t MONITOR_FIRST_CHANNEL = 0;  // ADC0 = A0

// Signal in a frame: 0..65535 = 0..100 % PWM duty = 0..10 V at the regulator input.
#ifndef SNAKE_FULL_SCALE_KPA    // -D: regulator pressure at 100 % signal (ITV2050: 900 kPa)
#define SNAKE_FULL_SCALE_KPA 900UL
#endif
#ifndef SNAKE_MAX_PRESSURE_KPA  // -D: the most any chamber may ever see; every setpoint is clamped
#define SNAKE_MAX_PRESSURE_KPA 650UL
#endif
#if SNAKE_MAX_PRESSURE_KPA > SNAKE_FULL_SCALE_KPA
#error "SNAKE_MAX_PRESSURE_KPA must not exceed SNAKE_FULL_SCALE_KPA"
#endif
// Rounded to nearest, as the host's HardwareProfile.to_signal rounds: 650 of 900 kPa is 47331,
// so a legitimate 0.65 MPa command is not reported CLAMPED.
static const uint16_t MAX_SIGNAL = (uint16_t)(
    (SNAKE_MAX_PRESSURE_KPA * 65535UL + SNAKE_FULL_SCALE_KPA / 2) / SNAKE_FULL_SCALE_KPA);

// No valid command for COMMAND_TIMEOUT_MS: safe state. The check trips 5 ms early so millis()'s
// 1-2 ms steps and one loop pass still land inside the promised 250 ms.
static const uint16_t COMMAND_TIMEOUT_MS = 250;
static const uint16_t WATCHDOG_TRIP_MS = COMMAND_TIMEOUT_MS - 5;
static const uint16_t STATUS_PERIOD_MS = 50;     // status rate when nothing changes

#endif
