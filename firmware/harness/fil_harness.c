/*
 * Firmware-in-the-loop harness: runs the compiled Uno firmware (ELF) in libsimavr, puts UART0 on
 * a pseudo-terminal and reports outputs with simulated timestamps, one line each on stdout:
 *
 *   pty <slave path>              once, before the simulation starts
 *   <t_ns> pin <pin> <0|1> [<pin> <0|1> ...]  digital pins whose driven level changed in one
 *                                   register write (PORT & DDR; an input reads 0, as the driver
 *                                   boards' pull-downs hold it)
 *   <t_ns> duty <arduino pin> <0..255>  a PWM pin's duty changed (sampled every 50 us, from the
 *                                   timer's compare register and COM bits: simavr 1.6 does not
 *                                   notify phase-correct PWM)
 *   <t_ns> reset                    the chip was reset (watchdog); seen within 2048 instructions
 *   <t_ns> delim                    the firmware read a frame delimiter (0x00) from UDR0
 *   <t_ns> wall <monotonic_ns>      with --wall, after each pin line: CLOCK_MONOTONIC then
 *                                   (for latency against host timestamps)
 *   exit <reason>                   on the way out
 *
 * Usage: fil_harness FIRMWARE.elf [--realtime] [--wall] [--link PATH]
 *   --realtime  throttle simulated time to the wall clock (for anything paced by the host clock)
 *   --link PATH make PATH a symlink to the pty slave (a stable port name across restarts);
 *               removed on SIGTERM/SIGINT.
 * The simulation stands still (no instruction runs, simulated time does not advance) for up to
 * 200 ms at a time while more than 256 bytes wait to go to the host, so a busy host does not lose
 * firmware output; after 200 ms it runs on (a host that stopped reading loses bytes, as it would
 * with a real board).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_cycle_timers.h"
#include "sim_elf.h"
#include "sim_time.h"
#include "uart_pty.h"

DEFINE_FIFO(uint8_t, uart_pty_fifo);  /* the static accessors of uart_pty's queues */

/* ATmega328P data-space addresses */
enum { PINB = 0x23, DDRB = 0x24, PORTB = 0x25, DDRC = 0x27, PORTC = 0x28, DDRD = 0x2A,
       PORTD = 0x2B, TCCR0A = 0x44, OCR0A = 0x47, OCR0B = 0x48, TCCR1A = 0x80, OCR1AL = 0x88,
       OCR1BL = 0x8A, TCCR2A = 0xB0, OCR2A = 0xB3, OCR2B = 0xB4 };

typedef struct { char name; uint8_t ddr, port; int first_pin; int npins; uint8_t last; } port_t;
static port_t ports[3] = {
    {'D', DDRD, PORTD, 0, 8, 0},   /* D0..D7 */
    {'B', DDRB, PORTB, 8, 6, 0},   /* D8..D13 */
    {'C', DDRC, PORTC, 14, 6, 0},  /* A0..A5 = D14..D19 */
};

/* PWM pins: arduino pin, port index, bit, TCCRxA, COM bit (non-inverting), OCR */
typedef struct { int pin; int port; int bit; uint8_t tccr; uint8_t com; uint8_t ocr; int last; } pwm_t;
static pwm_t pwms[6] = {
    {3, 0, 3, TCCR2A, 5, OCR2B, -1},  {5, 0, 5, TCCR0A, 5, OCR0B, -1},
    {6, 0, 6, TCCR0A, 7, OCR0A, -1},  {9, 1, 1, TCCR1A, 7, OCR1AL, -1},
    {10, 1, 2, TCCR1A, 5, OCR1BL, -1}, {11, 1, 3, TCCR2A, 7, OCR2A, -1},
};

static avr_t *avr;
static uart_pty_t uart;
static volatile sig_atomic_t stop_requested;
static int report_wall;

static uint64_t wall_ns(void);

static uint64_t now_ns(void) { return avr_cycles_to_nsec(avr, avr->cycle); }

static uint64_t wall_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

static void report_port(port_t *p) {
    uint8_t level = avr->data[p->port] & avr->data[p->ddr];
    uint8_t changed = level ^ p->last;
    if (!changed) return;
    /* One line per write: a reader never sees half of a change that happened at once. */
    char line[160];
    int n = snprintf(line, sizeof line, "%llu pin", (unsigned long long)now_ns());
    for (int i = 0; i < p->npins; i++)
        if (changed & (1u << i))
            n += snprintf(line + n, sizeof line - (size_t)n, " %d %d", p->first_pin + i,
                          (level >> i) & 1);
    puts(line);
    if (report_wall) printf("%llu wall %llu\n", (unsigned long long)now_ns(),
                            (unsigned long long)wall_ns());
    p->last = level;
}

/* Called after PORT or DDR writes: the data space already holds the new value. */
static void on_port_write(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq; (void)value;
    report_port((port_t *)param);
}

/* UDR0 reads go through the UART's own handler; we wrap it to stamp each 0x00 the firmware
 * actually takes from the UART (simavr queues input bytes well before the AVR reads them). */
enum { UDR0 = 0xC6 };
static avr_io_read_t udr_read_orig;
static void *udr_read_param;

static uint8_t on_udr_read(struct avr_t *a, avr_io_addr_t addr, void *param) {
    (void)param;
    uint8_t v = udr_read_orig(a, addr, udr_read_param);
    if (v == 0) printf("%llu delim\n", (unsigned long long)now_ns());
    return v;
}

static avr_cycle_count_t sample_pwm(struct avr_t *a, avr_cycle_count_t when, void *param) {
    (void)param;
    for (int i = 0; i < 6; i++) {
        pwm_t *w = &pwms[i];
        int duty;
        if (a->data[w->tccr] & (1u << w->com)) {
            duty = a->data[w->ocr];
        } else {
            port_t *p = &ports[w->port];
            duty = ((a->data[p->port] & a->data[p->ddr]) >> w->bit) & 1 ? 255 : 0;
        }
        if (duty != w->last) {
            printf("%llu duty %d %d\n", (unsigned long long)avr_cycles_to_nsec(a, when), w->pin, duty);
            w->last = duty;
        }
    }
    return when + avr_usec_to_cycles(a, 50);
}

static void on_signal(int sig) { (void)sig; stop_requested = 1; }

static void make_link(const char *link, const char *target) {
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.%d.tmp", link, (int)getpid());
    unlink(tmp);
    if (symlink(target, tmp) != 0 || rename(tmp, link) != 0) {
        fprintf(stderr, "fil_harness: cannot link %s -> %s: %s\n", link, target, strerror(errno));
        exit(2);
    }
}

static void remove_link(const char *link, const char *target) {
    char buf[4096];
    ssize_t n = readlink(link, buf, sizeof buf - 1);
    if (n < 0) return;
    buf[n] = 0;
    if (strcmp(buf, target) == 0) unlink(link);  /* only ours: a newer harness may own it */
}

int main(int argc, char **argv) {
    const char *elf = NULL, *link = NULL;
    int realtime = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--realtime")) realtime = 1;
        else if (!strcmp(argv[i], "--wall")) report_wall = 1;
        else if (!strcmp(argv[i], "--link") && i + 1 < argc) link = argv[++i];
        else if (argv[i][0] != '-' && !elf) elf = argv[i];
        else {
            fprintf(stderr, "usage: %s FIRMWARE.elf [--realtime] [--wall] [--link PATH]\n", argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--realtime] [--wall] [--link PATH]\n", argv[0]);
        return 2;
    }
    setvbuf(stdout, NULL, _IOLBF, 0);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "fil_harness: cannot read %s\n", elf);
        return 2;
    }
    strcpy(fw.mmcu, "atmega328p");  /* Arduino ELFs carry no .mmcu section */
    fw.frequency = 16000000;
    avr = avr_make_mcu_by_name(fw.mmcu);
    if (!avr) { fprintf(stderr, "fil_harness: no atmega328p core\n"); return 2; }
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    /* A low level on D2/D3 would otherwise make simavr poll INT0/INT1 every cycle. */
    avr_extint_set_strict_lvl_trig(avr, 0, 0);
    avr_extint_set_strict_lvl_trig(avr, 1, 0);

    uart_pty_init(avr, &uart);
    uart_pty_connect(&uart, '0');

    for (int i = 0; i < 3; i++) {
        avr_irq_t *base = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(ports[i].name), 0);
        avr_irq_register_notify(base + IOPORT_IRQ_REG_PORT, on_port_write, &ports[i]);
        avr_irq_register_notify(base + IOPORT_IRQ_DIRECTION_ALL, on_port_write, &ports[i]);
    }
    udr_read_orig = avr->io[AVR_DATA_TO_IO(UDR0)].r.c;
    udr_read_param = avr->io[AVR_DATA_TO_IO(UDR0)].r.param;
    if (!udr_read_orig) { fprintf(stderr, "fil_harness: no UDR0 read handler\n"); return 2; }
    avr->io[AVR_DATA_TO_IO(UDR0)].r.c = on_udr_read;
    avr_cycle_timer_register_usec(avr, 50, sample_pwm, NULL);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    if (link) make_link(link, uart.pty.slavename);
    printf("pty %s\n", uart.pty.slavename);

    uint64_t wall0 = wall_ns(), stall_since = 0;
    const char *reason = "stopped";
    for (unsigned long n = 0;; n++) {
        if (n % 2048 == 0) {
            if (stop_requested) break;
            if (!avr_cycle_timer_status(avr, sample_pwm, NULL)) {
                /* avr_reset (the AVR watchdog) drops every cycle timer: say so, sample on. */
                printf("%llu reset\n", (unsigned long long)now_ns());
                for (int i = 0; i < 6; i++) pwms[i].last = -1;
                avr_cycle_timer_register_usec(avr, 50, sample_pwm, NULL);
            }
            if (uart_pty_fifo_get_read_size(&uart.pty.in) > 256) {
                uint64_t w = wall_ns();
                if (!stall_since) stall_since = w;
                if (w - stall_since < 200000000ull) {
                    /* Host busy: the simulation stands still (no avr_run) until it catches up. */
                    usleep(200);
                    wall0 += wall_ns() - w;  /* a stall is not simulated time */
                    n--;                     /* check again before running any instruction */
                    continue;
                }
            } else {
                stall_since = 0;
            }
            if (realtime) {
                uint64_t sim = now_ns(), wall = wall_ns() - wall0;
                if (sim > wall + 200000) {
                    uint64_t ahead = sim - wall;
                    struct timespec ts = {(time_t)(ahead / 1000000000ull),
                                          (long)(ahead % 1000000000ull)};
                    nanosleep(&ts, NULL);
                }
            }
        }
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            reason = state == cpu_Done ? "done" : "crashed";
            break;
        }
    }
    if (link) remove_link(link, uart.pty.slavename);
    printf("exit %s\n", reason);
    fflush(stdout);
    /* uart_pty_stop can hang in 1.6; cancelling the thread and closing the master does not. */
    pthread_cancel(uart.thread);
    pthread_join(uart.thread, NULL);
    close(uart.pty.s);
    return 0;
}
