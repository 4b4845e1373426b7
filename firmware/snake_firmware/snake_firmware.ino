// Snake valve firmware for an Arduino Uno R3: six solenoid valves and three SMC ITV regulators,
// commanded by the host over USB serial with the binary protocol of firmware/PROTOCOL.md.
//
// Safety first: any output change comes only from a frame that passed COBS, CRC, version, type
// and length checks; no valid command for COMMAND_TIMEOUT_MS vents every valve and zeroes every
// setpoint; the AVR watchdog resets a hung loop; every setpoint is clamped to MAX_SIGNAL.
// The regulators' monitor outputs come back on A0-A2 and travel in every STATUS.
// Static memory only: no malloc, no String, no Arduino Serial (our own small UART driver counts
// hardware overruns and framing errors, which HardwareSerial hides).

#include <Arduino.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <string.h>
#include <util/crc16.h>

#include "config.h"

// ---------------------------------------------------------------------------------------------
// Protocol constants (PROTOCOL.md)
static const uint8_t TYPE_COMMAND = 0x01;
static const uint8_t TYPE_HELLO = 0x02;
static const uint8_t TYPE_READY = 0x81;
static const uint8_t TYPE_STATUS = 0x82;
#ifdef SNAKE_TEST_HOOKS
static const uint8_t TYPE_TEST_HANG = 0x7E;   // never in a flashed build (make TEST_HOOKS=1)
static const uint8_t TYPE_TEST_STALL = 0x7D;  // busy 30 ms (watchdog fed): fills the RX ring
#endif
static const uint8_t HEADER_LEN = 3;  // version, type, seq
static const uint8_t CRC_LEN = 2;
static const uint8_t MAX_FRAME = 48;  // decoded: header + body + crc
static const uint8_t MAX_ENCODED = MAX_FRAME + 1;  // COBS adds one byte per 254: PROTOCOL.md
static const uint8_t COMMAND_BODY = 7;
static const uint8_t STATUS_BODY = 39;
static const uint8_t FLAG_WATCHDOG = 0x01;
static const uint8_t FLAG_CLAMPED = 0x02;

// ---------------------------------------------------------------------------------------------
// UART0 driver: interrupt-driven ring buffers, sizes powers of two. Head and tail count bytes
// freely (mod 256) and index the ring masked, so a ring holds all RX_SIZE (TX_SIZE) bytes: full
// is head - tail == size, empty head == tail.
// Receive errors travel in-stream: two bit arrays parallel to rx_buf mark, per stored byte, "bytes
// were lost just before this one" (hardware DOR, or the ring was full) and "this byte had a UART
// stop-bit error". The frame that contains a marked byte is the damaged one, so exactly that
// frame is dropped and counted once (PROTOCOL.md), however late the main loop reads it.
static const uint8_t RX_SIZE = 128;
static const uint8_t TX_SIZE = 64;
static const int16_t RX_LOST_BEFORE = 0x100;  // uart_read flags above the byte
static const int16_t RX_BAD_STOP_BIT = 0x200;
static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_lost_mark[RX_SIZE / 8], rx_fe_mark[RX_SIZE / 8];
static volatile uint8_t rx_head, rx_tail;
static volatile bool rx_lost;  // ring was full: mark the next stored byte
static volatile uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;

ISR(USART_RX_vect) {
  uint8_t status = UCSR0A;
  uint8_t c = UDR0;
  uint8_t head = rx_head;
  if ((uint8_t)(head - rx_tail) == RX_SIZE) {
    rx_lost = true;
    return;
  }
  uint8_t slot = (uint8_t)(head & (RX_SIZE - 1));
  uint8_t idx = (uint8_t)(slot >> 3), bit = (uint8_t)_BV(slot & 7);
  if ((status & _BV(DOR0)) || rx_lost) {
    rx_lost_mark[idx] |= bit;
  } else {
    rx_lost_mark[idx] &= (uint8_t)~bit;
  }
  if (status & _BV(FE0)) {
    rx_fe_mark[idx] |= bit;
  } else {
    rx_fe_mark[idx] &= (uint8_t)~bit;
  }
  rx_lost = false;
  rx_buf[slot] = c;
  rx_head = (uint8_t)(head + 1);
}

ISR(USART_UDRE_vect) {
  if (tx_head == tx_tail) {
    UCSR0B &= (uint8_t)~_BV(UDRIE0);
    return;
  }
  UDR0 = tx_buf[tx_tail & (TX_SIZE - 1)];
  tx_tail = (uint8_t)(tx_tail + 1);
}

static void uart_begin(uint32_t baud) {
  uint16_t setting = (uint16_t)((F_CPU / 4 / baud - 1) / 2);  // U2X mode, as the Arduino core
  UCSR0A = _BV(U2X0);
  UBRR0H = (uint8_t)(setting >> 8);
  UBRR0L = (uint8_t)setting;
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);  // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

// The next byte with its RX_LOST_BEFORE / RX_BAD_STOP_BIT marks, or -1 if none is waiting.
static int16_t uart_read() {
  uint8_t tail = rx_tail;
  if (rx_head == tail) return -1;
  uint8_t slot = (uint8_t)(tail & (RX_SIZE - 1));
  uint8_t idx = (uint8_t)(slot >> 3), bit = (uint8_t)_BV(slot & 7);
  int16_t c = rx_buf[slot];
  if (rx_lost_mark[idx] & bit) c |= RX_LOST_BEFORE;
  if (rx_fe_mark[idx] & bit) c |= RX_BAD_STOP_BIT;
  rx_tail = (uint8_t)(tail + 1);
  return c;
}

static uint8_t tx_free() {
  return (uint8_t)(TX_SIZE - (uint8_t)(tx_head - tx_tail));
}

// Queues a whole encoded frame, or drops it if the queue does not drain within TX_WAIT_US. The
// wait does not feed the hardware watchdog: a stuck transmitter must not keep a hung chip alive.
static const uint16_t TX_WAIT_US = 10000;  // 115 bytes at 115200 baud; the queue holds 64
static uint32_t tx_dropped;                 // frames dropped so (not reported: debugging only)

static void uart_write_frame(const uint8_t* data, uint8_t len) {
  uint32_t start = micros();
  while (tx_free() < len) {
    if ((uint32_t)(micros() - start) > TX_WAIT_US) {
      tx_dropped++;
      return;
    }
  }
  uint8_t head = tx_head;
  for (uint8_t i = 0; i < len; i++) {
    tx_buf[head & (TX_SIZE - 1)] = data[i];
    head = (uint8_t)(head + 1);
  }
  tx_head = head;
  UCSR0B |= _BV(UDRIE0);
}

// ---------------------------------------------------------------------------------------------
// State and counters
static uint32_t good_frames, crc_errors, framing_errors, overruns, rejected;
static uint8_t applied_valves;       // bit k = valve k
static uint16_t applied_signal[3];   // after the clamp
static uint8_t flags = FLAG_WATCHDOG;  // safe until the first valid command
static uint8_t ack_seq, tx_seq;
static uint32_t last_command_ms, last_status_ms, last_ready_ms;
static bool ready_pending;  // a HELLO asked for READY; sent at most once per READY_GAP_MS
static const uint8_t READY_GAP_MS = 20;
// In .noinit: written in .init3, before __do_clear_bss (.init4) would zero a .bss variable.
static uint8_t reset_cause __attribute__((section(".noinit")));

// Saved before the Arduino core runs: a watchdog reset leaves the WDT on with a 15 ms period.
// Optiboot (the Uno's bootloader) clears MCUSR before it starts the sketch; version 6 and later
// leave the value in r2, which nothing before .init3 touches. An older Optiboot leaves MCUSR 0
// and r2 undefined: then the field is unreliable (PROTOCOL.md).
void early_init() __attribute__((naked, used, section(".init3")));
void early_init() {
  uint8_t cause = MCUSR;
  if (cause == 0) __asm__ __volatile__("mov %0, r2" : "=r"(cause));
  reset_cause = (uint8_t)(cause & 0x0F);  // PORF EXTRF BORF WDRF
  MCUSR = 0;
  wdt_disable();
}

// ---------------------------------------------------------------------------------------------
// Regulator PWM: timers 1 and 2 in 8-bit phase-correct mode (490 Hz, the Arduino core's setup),
// written directly rather than through analogWrite. The outputs OC1A (D9), OC1B (D10) and OC2A
// (D11) are connected once, after their compare registers hold 0, and stay connected: in
// phase-correct mode a compare value of 0 is a steady low and 255 a steady high, so a duty change
// is one compare-register write, which the timer's double buffer applies whole at the next TOP
// (within one 2 ms period). analogWrite instead switches the pin between port and timer at 0 and
// 255 and connects the timer before writing the compare value, which showed a stale duty.
static void pwm_begin() {
  OCR1A = 0;
  OCR1B = 0;
  OCR2A = 0;
  TCCR1B = _BV(CS11) | _BV(CS10);                  // clk/64
  TCCR1A = _BV(COM1A1) | _BV(COM1B1) | _BV(WGM10);  // phase-correct 8-bit, non-inverting A, B
  TCCR2B = _BV(CS22);                              // clk/64
  TCCR2A = _BV(COM2A1) | _BV(WGM20);               // phase-correct, non-inverting A; OC2B (D3,
                                                   // a valve) stays a port pin
}

// ---------------------------------------------------------------------------------------------
// Regulator monitors: the ADC converts A0, A1, A2 in turn, never waiting: loop() collects a
// finished conversion and starts the next (104 us each at clk/128), so each reading is at most
// about 0.4 ms old plus one loop pass.
static uint16_t monitor[3];  // raw counts 0..1023 = 0..5 V (AVCC reference)
static uint8_t monitor_channel;

static void adc_start(uint8_t channel) {
  ADMUX = (uint8_t)(_BV(REFS0) | (MONITOR_FIRST_CHANNEL + channel));  // AVCC reference
  ADCSRA |= _BV(ADSC);
}

// Returns true when a conversion finished (and the next one was started).
static bool poll_adc() {
  if (ADCSRA & _BV(ADSC)) return false;
  monitor[monitor_channel] = ADC;
  monitor_channel = (uint8_t)(monitor_channel == 2 ? 0 : monitor_channel + 1);
  adc_start(monitor_channel);
  return true;
}

static void adc_begin() {
  DIDR0 |= (uint8_t)(0x07 << MONITOR_FIRST_CHANNEL);  // no digital input buffers on A0-A2
  ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);  // 125 kHz ADC clock
  monitor_channel = 0;
  adc_start(0);
  for (uint8_t done = 0; done < 3;) done = (uint8_t)(done + poll_adc());  // first STATUS is real
}

static void set_outputs(uint8_t valves, const uint16_t signal[3]) {
  // One write to PORTD changes all six valves at once.
  PORTD = (uint8_t)((PORTD & (uint8_t)~VALVE_MASK) | (uint8_t)((valves & 0x3F) << VALVE_FIRST_BIT));
  applied_valves = (uint8_t)(valves & 0x3F);
  uint8_t duty[3];
  for (uint8_t i = 0; i < 3; i++) {
    applied_signal[i] = signal[i];
    duty[i] = (uint8_t)(((uint32_t)signal[i] * 255UL + 32767UL) / 65535UL);
  }
  OCR1A = duty[0];  // D9, tail
  OCR1B = duty[1];  // D10, middle
  OCR2A = duty[2];  // D11, head
}

static void set_safe() {
  static const uint16_t zero[3] = {0, 0, 0};
  set_outputs(0, zero);
}

// ---------------------------------------------------------------------------------------------
// Framing: CRC-16/CCITT-FALSE, COBS, send
static uint16_t crc16(const uint8_t* data, uint8_t len) {
  uint16_t crc = 0xFFFF;
  for (uint8_t i = 0; i < len; i++) crc = _crc_xmodem_update(crc, data[i]);
  return crc;
}

// Returns the decoded length, or -1 if `in` is not valid COBS or does not fit `out`.
static int16_t cobs_decode(const uint8_t* in, uint8_t len, uint8_t* out, uint8_t cap) {
  uint8_t o = 0;
  uint16_t i = 0;
  while (i < len) {
    uint8_t code = in[i];
    if (code == 0 || i + code > len) return -1;
    for (uint8_t j = 1; j < code; j++) {
      if (o >= cap) return -1;
      out[o++] = in[i + j];
    }
    i += code;
    if (code != 0xFF && i < len) {
      if (o >= cap) return -1;
      out[o++] = 0;
    }
  }
  return o;
}

static void send_frame(uint8_t type, const uint8_t* body, uint8_t body_len) {
  uint8_t raw[MAX_FRAME];
  uint8_t wire[MAX_ENCODED + 1];  // block + delimiter
  uint8_t w = 0;
  raw[0] = PROTOCOL_VERSION;
  raw[1] = type;
  raw[2] = tx_seq++;
  memcpy(raw + HEADER_LEN, body, body_len);
  uint8_t n = (uint8_t)(HEADER_LEN + body_len);
  uint16_t crc = crc16(raw, n);
  raw[n++] = (uint8_t)(crc >> 8);
  raw[n++] = (uint8_t)crc;
  // COBS encode on the fly: for each run, emit the code then the run's bytes.
  uint8_t start = 0;
  while (start <= n) {
    uint8_t end = start;
    while (end < n && raw[end] != 0 && end - start < 254) end++;
    uint8_t run_len = (uint8_t)(end - start);
    wire[w++] = (uint8_t)(run_len + 1);
    for (uint8_t i = start; i < end; i++) wire[w++] = raw[i];
    if (end - start == 254 && end < n) {
      start = end;  // 0xFF block: no implied zero
    } else {
      start = (uint8_t)(end + 1);  // skip the zero this block stands for
    }
  }
  wire[w++] = 0x00;
  uart_write_frame(wire, w);
}

static void put_u16(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t* p, uint32_t v) {
  for (uint8_t i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static void send_ready() {
  uint8_t body[8];
  body[0] = FW_VERSION_MAJOR;
  body[1] = FW_VERSION_MINOR;
  body[2] = FW_VERSION_PATCH;
  body[3] = reset_cause;
  put_u16(body + 4, MAX_SIGNAL);
  put_u16(body + 6, COMMAND_TIMEOUT_MS);
  send_frame(TYPE_READY, body, sizeof body);
  last_ready_ms = millis();
  ready_pending = false;
}

static void send_status() {
  uint8_t body[STATUS_BODY];
  body[0] = ack_seq;
  body[1] = applied_valves;
  for (uint8_t i = 0; i < 3; i++) put_u16(body + 2 + 2 * i, applied_signal[i]);
  body[8] = flags;
  put_u32(body + 9, good_frames);
  put_u32(body + 13, crc_errors);
  put_u32(body + 17, framing_errors);
  put_u32(body + 21, overruns);
  put_u32(body + 25, rejected);
  put_u32(body + 29, millis());
  for (uint8_t i = 0; i < 3; i++) put_u16(body + 33 + 2 * i, monitor[i]);
  send_frame(TYPE_STATUS, body, sizeof body);
  last_status_ms = millis();
}

// ---------------------------------------------------------------------------------------------
// Receiving: a frame is acted on only after every check passed.
static void handle_frame(const uint8_t* raw, uint8_t len) {
  if (len < HEADER_LEN + CRC_LEN) {
    framing_errors++;
    return;
  }
  uint16_t crc = (uint16_t)((uint16_t)raw[len - 2] << 8 | raw[len - 1]);
  if (crc16(raw, (uint8_t)(len - CRC_LEN)) != crc) {
    crc_errors++;
    return;
  }
  uint8_t body_len = (uint8_t)(len - HEADER_LEN - CRC_LEN);
  const uint8_t* body = raw + HEADER_LEN;
  if (raw[0] != PROTOCOL_VERSION) {
    rejected++;
    return;
  }
  if (raw[1] == TYPE_COMMAND && body_len == COMMAND_BODY && (body[0] & 0xC0) == 0) {
    good_frames++;
    uint16_t signal[3];
    bool clamped = false;
    for (uint8_t i = 0; i < 3; i++) {
      signal[i] = (uint16_t)(body[1 + 2 * i] | (uint16_t)body[2 + 2 * i] << 8);
      if (signal[i] > MAX_SIGNAL) {
        signal[i] = MAX_SIGNAL;
        clamped = true;
      }
    }
    set_outputs(body[0], signal);
    ack_seq = raw[2];
    last_command_ms = millis();
    uint8_t old = flags;
    flags = clamped ? FLAG_CLAMPED : 0;
    if (old & FLAG_WATCHDOG) send_status();  // the host sees the recovery at once
  } else if (raw[1] == TYPE_HELLO && body_len == 0) {
    good_frames++;
    ready_pending = true;  // loop() answers, at most once per READY_GAP_MS: a flood gets few
#ifdef SNAKE_TEST_HOOKS
  } else if (raw[1] == TYPE_TEST_HANG && body_len == 0) {
    for (;;) {
      __asm__ __volatile__("nop");  // test builds only: a hung loop for the hardware watchdog
    }
  } else if (raw[1] == TYPE_TEST_STALL && body_len == 0) {
    uint32_t t0 = millis();  // test builds only: a slow loop, so the receive ring overflows
    while (millis() - t0 < 30) wdt_reset();
#endif
  } else {
    rejected++;  // unknown type, wrong body length or valve bits beyond the six
  }
}

static uint8_t enc_buf[MAX_ENCODED];
static uint8_t enc_len;
// Why the frame being assembled will be dropped at its delimiter, counted there once. An overrun
// outranks a framing error (PROTOCOL.md's order).
static const uint8_t BAD_NONE = 0, BAD_FRAMING = 1, BAD_OVERRUN = 2;
static uint8_t enc_bad;

static void poll_uart() {
  for (uint8_t budget = 0; budget < 64; budget++) {
    int16_t r = uart_read();
    if (r < 0) return;
    if (r & RX_LOST_BEFORE) enc_bad = BAD_OVERRUN;  // bytes of this frame are missing
    if ((r & RX_BAD_STOP_BIT) && enc_bad == BAD_NONE) enc_bad = BAD_FRAMING;
    uint8_t c = (uint8_t)r;
    // A byte with a stop-bit error is not trusted as a delimiter; the next good 0x00 ends it.
    if (c == 0 && !(r & RX_BAD_STOP_BIT)) {
      if (enc_bad == BAD_OVERRUN) {
        overruns++;
      } else if (enc_bad == BAD_FRAMING) {
        framing_errors++;
      } else if (enc_len > 0) {
        uint8_t raw[MAX_FRAME];
        int16_t n = cobs_decode(enc_buf, enc_len, raw, sizeof raw);
        if (n < 0) {
          framing_errors++;
        } else {
          handle_frame(raw, (uint8_t)n);
        }
      }
      enc_len = 0;
      enc_bad = BAD_NONE;
    } else if (enc_bad == BAD_NONE) {
      if (enc_len >= sizeof enc_buf) {
        enc_bad = BAD_FRAMING;  // longer than any frame
      } else {
        enc_buf[enc_len++] = c;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
void setup() {
  PORTD &= (uint8_t)~VALVE_MASK;  // low before they become outputs: valves stay vented
  DDRD |= VALVE_MASK;
  for (uint8_t i = 0; i < 3; i++) {
    digitalWrite(REGULATOR_PINS[i], LOW);
    pinMode(REGULATOR_PINS[i], OUTPUT);
  }
  set_safe();
  pwm_begin();
  adc_begin();
  uart_begin(SNAKE_BAUD);
  sei();
  wdt_enable(WDTO_120MS);
  send_ready();
  send_status();
}

void loop() {
  wdt_reset();
  poll_uart();
  poll_adc();
  uint32_t now = millis();
  if (!(flags & FLAG_WATCHDOG) && now - last_command_ms >= WATCHDOG_TRIP_MS) {
    set_safe();
    flags |= FLAG_WATCHDOG;  // CLAMPED keeps describing the last COMMAND
    send_status();
  }
  if (now - last_status_ms >= STATUS_PERIOD_MS) send_status();
  if (ready_pending && now - last_ready_ms >= READY_GAP_MS) send_ready();
}
