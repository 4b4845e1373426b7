/*
 * Firmware-in-the-loop harness: runs the compiled Uno firmware (ELF) in libsimavr, puts UART0 on
 * a pseudo-terminal and reports outputs with simulated timestamps, one line each on stdout:
 *
 *   pty <slave path>              once, before the simulation starts
 *   <t_ns> pin <pin> <0|1> [<pin> <0|1> ...]  digital pins whose driven level changed in one
 *                                   register write (PORT & DDR; an input reads 0, as the driver
 *                                   boards' pull-downs hold it)
 *   <t_ns> duty <arduino pin> <0..255>  a PWM pin's duty changed (read from the timer's compare
 *                                   register and COM bit after every write to a timer control,
 *                                   compare or port register, and every 50 us: simavr 1.6 does
 *                                   not notify phase-correct PWM)
 *   <t_ns> pressure <p0> <p1> <p2>  delivered pressures of the simulated regulators (Pa, rounded),
 *                                   every millisecond of simulated time in which any of them moved
 *                                   by 1 Pa or more (below)
 *   <t_ns> reset                    the chip was reset (watchdog); seen within 2048 instructions
 *   <t_ns> delim                    the firmware read a frame delimiter (0x00) from UDR0
 *   <t_ns> hold                     --host-paced: simulated time stands still from here until
 *                                   the host's next byte
 *   <t_ns> wall <monotonic_ns>      with --wall, after each pin line: CLOCK_MONOTONIC then
 *                                   (for latency against host timestamps)
 *   exit <reason>                   on the way out
 *
 * Usage: fil_harness FIRMWARE.elf [--realtime] [--host-paced] [--wall] [--quiet] [--link PATH]
 *            [--tau S] [--full-scale-pa PA] [--monitor-v LO,HI] [--supply-loss-at S]
 *   --realtime  throttle simulated time to the wall clock (for anything paced by the host clock).
 *               Simulated time never runs ahead to catch up: if the harness itself was not
 *               scheduled, that wall time is lost, not run at once (running it at once would
 *               deliver the host's frames of that time in a burst and then leave the firmware's
 *               watchdog a gap the host never left).
 *   --host-paced  simulated time also stands still while the host has sent nothing for 200 ms
 *               of it (HOST_SILENCE_NS), until its next byte: a stalled host never trips the
 *               firmware's 250 ms command watchdog, and the 120 ms (+10 %) hardware watchdog
 *               still resets a loop that hangs within 60 ms of the host's last byte (as a
 *               frame that hangs it does). For tests whose subject is not the command watchdog,
 *               on a loaded machine; a real board, and the virtual Uno, run on. The firmware's
 *               own UART queue is not looked at: a firmware that left received bytes unread
 *               for 200 ms would be held with them.
 *   --link PATH make PATH a symlink to the pty slave (a stable port name across restarts);
 *               removed on SIGTERM/SIGINT.
 *   --quiet     print only the pty and exit lines (for a long-running virtual board)
 *
 * The three regulators (firmware/WIRING.md), simulated every 50 us of simulated time from the
 * PWM duty of D9, D10, D11:
 *   duty -> 0-5 V pin (100 k pull-down when the pin is not driven) -> two-pole RC ladder (10 k,
 *   1 uF, 10 k, 1 uF) -> LM358 gain 2 (output 0 .. 22.5 V) = command voltage;
 *   target pressure = command / 10 V x full scale (clipped to 0 .. full scale), 0 from the supply
 *   loss on (--supply-loss-at S, simulated seconds since start: the air supply is gone);
 *   delivered pressure: first-order lag towards the target, time constant --tau S;
 *   monitor output = LO + (HI - LO) x delivered / full scale volts (--monitor-v, the ITV's
 *   1-5 V), fed in millivolts to ADC0, ADC1, ADC2 (A0-A2), scaled by 1024/1023 so simavr's
 *   conversion (x 1023 / AVCC) gives the chip's count (x 1024 / AVCC). AVCC = AREF = VCC = 5 V.
 * Defaults: --tau 0.15 --full-scale-pa 900000 --monitor-v 1,5 (config/hardware_itv2050.yaml).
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

#include <math.h>

#include "avr_adc.h"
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

/* The regulator chain of each PWM pin (pwms[3..5] = D9, D10, D11). */
typedef struct { double v1, v2, pressure; uint32_t monitor_mv; } regulator_t;
static regulator_t regs[3];
static double reg_tau = 0.15, full_scale_pa = 900000.0, monitor_lo = 1.0, monitor_hi = 5.0;
static double supply_loss_at = -1.0;  /* simulated seconds; < 0: never */
static int quiet;
static avr_irq_t *adc_irq;
static double reported[3] = {-1, -1, -1};
static uint64_t next_report_ns;

enum { STEP_US = 50 };
/* --realtime: how far simulated time may fall behind the wall clock and still catch up. */
static const uint64_t CATCH_UP_MAX_NS = 10000000ull;
/* --host-paced: host silence (simulated) after which simulated time waits for the host;
 * between the hardware watchdog's 120 ms (+10 %) and the command watchdog's 250 ms. */
static const uint64_t HOST_SILENCE_NS = 200000000ull;
/* simavr 1.6 converts mV * 1023 / AVCC where the chip converts V * 1024 / AVCC (datasheet):
 * the monitor voltage goes in scaled by 1024 / 1023, so the firmware reads the chip's count. */
static const double ADC_SCALE = 1024.0 / 1023.0, AVCC_MV = 5000.0;
static const double R_FILTER = 10e3, C_FILTER = 1e-6, R_PULLDOWN = 100e3, GAIN = 2.0,
                    OPAMP_MAX_V = 22.5, COMMAND_FULL_SCALE_V = 10.0, PIN_HIGH_V = 5.0;

static void step_regulators(struct avr_t *a, uint64_t t_ns) {
    const double dt = STEP_US * 1e-6;
    const double lag = 1.0 - exp(-dt / reg_tau);
    int supply = supply_loss_at < 0 || (double)t_ns * 1e-9 < supply_loss_at;
    for (int i = 0; i < 3; i++) {
        pwm_t *w = &pwms[3 + i];
        port_t *p = &ports[w->port];
        regulator_t *r = &regs[i];
        /* The pin drives duty/255 x 5 V on average (the 490 Hz ripple is filtered out); an
         * input pin leaves node 1 to discharge through R1 and the 100 k pull-down. */
        int driven = (a->data[p->ddr] >> w->bit) & 1;
        double u = driven ? PIN_HIGH_V * (w->last < 0 ? 0 : w->last) / 255.0 : 0.0;
        double r_in = driven ? R_FILTER : R_FILTER + R_PULLDOWN;
        double i1 = (u - r->v1) / r_in, i12 = (r->v1 - r->v2) / R_FILTER;
        r->v1 += (i1 - i12) * dt / C_FILTER;
        r->v2 += i12 * dt / C_FILTER;
        double command = fmin(fmax(GAIN * r->v2, 0.0), OPAMP_MAX_V);
        double target = supply ? fmin(command / COMMAND_FULL_SCALE_V, 1.0) * full_scale_pa : 0.0;
        r->pressure += (target - r->pressure) * lag;
        double volts = monitor_lo + (monitor_hi - monitor_lo) * r->pressure / full_scale_pa;
        /* At or above AVCC the chip reads 1023 (the pin's clamp diodes hold it near 5 V). */
        uint32_t mv = (uint32_t)lround(fmin(volts * 1000.0 * ADC_SCALE, AVCC_MV));
        if (mv != r->monitor_mv) {
            r->monitor_mv = mv;
            avr_raise_irq(adc_irq + ADC_IRQ_ADC0 + i, mv);
        }
    }
    if (quiet || t_ns < next_report_ns) return;
    int moved = 0;
    for (int i = 0; i < 3; i++) moved |= fabs(regs[i].pressure - reported[i]) >= 1.0;
    if (!moved) return;
    for (int i = 0; i < 3; i++) reported[i] = regs[i].pressure;
    printf("%llu pressure %.0f %.0f %.0f\n", (unsigned long long)t_ns, regs[0].pressure,
           regs[1].pressure, regs[2].pressure);
    next_report_ns = t_ns + 1000000ull;
}

static void report_port(port_t *p) {
    uint8_t level = avr->data[p->port] & avr->data[p->ddr];
    uint8_t changed = level ^ p->last;
    if (!changed) return;
    if (quiet) {
        p->last = level;
        return;
    }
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
static void update_duties(struct avr_t *a, uint64_t t_ns);

static void on_port_write(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq; (void)value;
    report_port((port_t *)param);
    update_duties(avr, now_ns());
}

/* UDR0 reads go through the UART's own handler; we wrap it to stamp each 0x00 the firmware
 * actually takes from the UART (simavr queues input bytes well before the AVR reads them). */
enum { UDR0 = 0xC6 };
static avr_io_read_t udr_read_orig;
static void *udr_read_param;

static uint8_t on_udr_read(struct avr_t *a, avr_io_addr_t addr, void *param) {
    (void)param;
    uint8_t v = udr_read_orig(a, addr, udr_read_param);
    if (v == 0 && !quiet) printf("%llu delim\n", (unsigned long long)now_ns());
    return v;
}

/* The duty each PWM pin shows now: the compare register while the timer drives the pin (COM
 * bit set), else the port level (0 or 255). Evaluated after every write to a timer's control or
 * compare register and to a port, so every state the pins pass through is reported, however
 * briefly it lasted, and on the 50 us sampler as well. */
static void update_duties(struct avr_t *a, uint64_t t_ns) {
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
            if (!quiet) printf("%llu duty %d %d\n", (unsigned long long)t_ns, w->pin, duty);
            w->last = duty;
        }
    }
}

static avr_cycle_count_t sample_pwm(struct avr_t *a, avr_cycle_count_t when, void *param) {
    (void)param;
    update_duties(a, avr_cycles_to_nsec(a, when));
    step_regulators(a, avr_cycles_to_nsec(a, when));
    return when + avr_usec_to_cycles(a, STEP_US);
}

/* Timer registers: simavr's own write handler (if any) runs first, then the duties are read. */
typedef struct { avr_io_write_t c; void *param; } io_write_t;
static const uint8_t TIMER_REGS[] = {TCCR0A, OCR0A, OCR0B, TCCR1A, OCR1AL, OCR1AL + 1, OCR1BL,
                                     OCR1BL + 1, TCCR2A, OCR2A, OCR2B};
static io_write_t timer_orig[sizeof TIMER_REGS];

static void on_timer_write(struct avr_t *a, avr_io_addr_t addr, uint8_t v, void *param) {
    io_write_t *orig = (io_write_t *)param;
    if (orig->c) orig->c(a, addr, v, orig->param);
    else a->data[addr] = v;
    update_duties(a, avr_cycles_to_nsec(a, a->cycle));
}

static void wrap_timer_writes(void) {
    for (size_t i = 0; i < sizeof TIMER_REGS; i++) {
        int io = AVR_DATA_TO_IO(TIMER_REGS[i]);
        timer_orig[i].c = avr->io[io].w.c;
        timer_orig[i].param = avr->io[io].w.param;
        avr->io[io].w.c = on_timer_write;
        avr->io[io].w.param = &timer_orig[i];
    }
}

/* --host-paced: simulated time of the newest host byte handed to the UART (which receives it
 * at the baud rate; its queue of at most 64 bytes is read within 6 ms). */
static volatile uint64_t last_input_ns;  /* written by uart_pty's thread (its flush) */

static void on_uart_input(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq; (void)value; (void)param;
    last_input_ns = now_ns();
}

/* Let 200 us of wall time pass with no instruction run; it is not simulated time. */
static void stand_still(uint64_t *wall0) {
    uint64_t w = wall_ns();
    usleep(200);
    *wall0 += wall_ns() - w;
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

static const char USAGE[] =
    "usage: %s FIRMWARE.elf [--realtime] [--host-paced] [--wall] [--quiet] [--link PATH]\n"
    "       [--tau S] [--full-scale-pa PA] [--monitor-v LO,HI] [--supply-loss-at S]\n";

/* A number from argv, or exit 2 with one line naming the option, the value and the range. */
static double number_arg(const char *option, const char *text, double lo, double hi) {
    char *end;
    errno = 0;
    double v = strtod(text, &end);
    if (errno || end == text || *end || !(v >= lo && v <= hi)) {
        fprintf(stderr, "fil_harness: %s %s: allowed a number from %g to %g\n", option, text, lo, hi);
        exit(2);
    }
    return v;
}

int main(int argc, char **argv) {
    const char *elf = NULL, *link = NULL;
    int realtime = 0, host_paced = 0;
    for (int i = 1; i < argc; i++) {
        const char *value = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(argv[i], "--realtime")) realtime = 1;
        else if (!strcmp(argv[i], "--host-paced")) host_paced = 1;
        else if (!strcmp(argv[i], "--wall")) report_wall = 1;
        else if (!strcmp(argv[i], "--quiet")) quiet = 1;
        else if (!strcmp(argv[i], "--link") && value) link = argv[++i];
        else if (!strcmp(argv[i], "--tau") && value)
            reg_tau = number_arg(argv[i], argv[i + 1], 1e-4, 100.0), i++;
        else if (!strcmp(argv[i], "--full-scale-pa") && value)
            full_scale_pa = number_arg(argv[i], argv[i + 1], 1.0, 1e8), i++;
        else if (!strcmp(argv[i], "--supply-loss-at") && value)
            supply_loss_at = number_arg(argv[i], argv[i + 1], 0.0, 1e9), i++;
        else if (!strcmp(argv[i], "--monitor-v") && value) {
            char lo[64], *comma;
            snprintf(lo, sizeof lo, "%s", argv[++i]);
            comma = strchr(lo, ',');
            if (!comma) {
                fprintf(stderr, "fil_harness: --monitor-v %s: allowed LO,HI volts, "
                        "0 <= LO < HI <= 5\n", argv[i]);
                return 2;
            }
            *comma = 0;
            monitor_lo = number_arg("--monitor-v LO", lo, 0.0, 5.0);
            monitor_hi = number_arg("--monitor-v HI", comma + 1, 0.0, 5.0);
            if (!(monitor_lo < monitor_hi)) {
                fprintf(stderr, "fil_harness: --monitor-v %s: allowed 0 <= LO < HI <= 5\n", argv[i]);
                return 2;
            }
        }
        else if (argv[i][0] != '-' && !elf) elf = argv[i];
        else {
            fprintf(stderr, USAGE, argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, USAGE, argv[0]);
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
    avr->vcc = avr->avcc = avr->aref = (uint32_t)AVCC_MV;  /* the Uno's USB 5 V, ADC reference */
    adc_irq = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, 0);
    if (!adc_irq) { fprintf(stderr, "fil_harness: no ADC\n"); return 2; }
    for (int i = 0; i < 3; i++) {
        regs[i].monitor_mv = (uint32_t)lround(monitor_lo * 1000.0 * ADC_SCALE);
        avr_raise_irq(adc_irq + ADC_IRQ_ADC0 + i, regs[i].monitor_mv);
    }
    /* A low level on D2/D3 would otherwise make simavr poll INT0/INT1 every cycle. */
    avr_extint_set_strict_lvl_trig(avr, 0, 0);
    avr_extint_set_strict_lvl_trig(avr, 1, 0);

    uart_pty_init(avr, &uart);
    uart_pty_connect(&uart, '0');
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT),
                            on_uart_input, NULL);

    for (int i = 0; i < 3; i++) {
        avr_irq_t *base = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(ports[i].name), 0);
        avr_irq_register_notify(base + IOPORT_IRQ_REG_PORT, on_port_write, &ports[i]);
        avr_irq_register_notify(base + IOPORT_IRQ_DIRECTION_ALL, on_port_write, &ports[i]);
    }
    udr_read_orig = avr->io[AVR_DATA_TO_IO(UDR0)].r.c;
    udr_read_param = avr->io[AVR_DATA_TO_IO(UDR0)].r.param;
    if (!udr_read_orig) { fprintf(stderr, "fil_harness: no UDR0 read handler\n"); return 2; }
    avr->io[AVR_DATA_TO_IO(UDR0)].r.c = on_udr_read;
    wrap_timer_writes();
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
    int holding = 0;  /* --host-paced: in a hold (reported once, as it starts) */
    const char *reason = "stopped";
    for (unsigned long n = 0;; n++) {
        if (n % 2048 == 0) {
            if (stop_requested) break;
            if (!avr_cycle_timer_status(avr, sample_pwm, NULL)) {
                /* avr_reset (the AVR watchdog) drops every cycle timer: say so, sample on. */
                if (!quiet) printf("%llu reset\n", (unsigned long long)now_ns());
                for (int i = 0; i < 6; i++) pwms[i].last = -1;
                avr_cycle_timer_register_usec(avr, 50, sample_pwm, NULL);
            }
            /* uart_pty's fifos: `out` holds the host's bytes not yet handed to the UART (the
             * UART takes them when it has room, while instructions run), `in` the firmware's
             * bytes not yet written to the host. */
            if (host_paced && uart_pty_fifo_isempty(&uart.pty.out)
                    && now_ns() - last_input_ns > HOST_SILENCE_NS) {
                /* The host is silent: hold simulated time until its next byte. */
                if (!holding && !quiet) printf("%llu hold\n", (unsigned long long)now_ns());
                holding = 1;
                stand_still(&wall0);
                n--;  /* check again before running any instruction */
                continue;
            }
            holding = 0;
            if (uart_pty_fifo_get_read_size(&uart.pty.in) > 256) {
                uint64_t w = wall_ns();
                if (!stall_since) stall_since = w;
                if (w - stall_since < 200000000ull) {
                    /* Host busy: the simulation stands still (no avr_run) until it catches up. */
                    stand_still(&wall0);
                    n--;  /* check again before running any instruction */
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
                } else if (wall > sim + CATCH_UP_MAX_NS) {
                    wall0 += wall - sim - CATCH_UP_MAX_NS;  /* not scheduled: that time is lost */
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
