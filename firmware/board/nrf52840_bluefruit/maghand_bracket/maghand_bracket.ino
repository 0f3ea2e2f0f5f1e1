// MagHand bracket on an nRF52840 board (Adafruit Feather nRF52840 or similar) with the
// Adafruit nRF52 Arduino core and its Bluefruit library. This file is only the board layer:
// Wire for I2C, digitalWrite for the clock multiplexer, micros() for the clock, and the GATT
// service of docs/protocol.md. Everything else lives in the MagHandCore library (firmware/src).
// Build (from the repository root):
//   arduino-cli compile --fqbn adafruit:nrf52:feather52840 --library firmware
//       firmware/board/nrf52840_bluefruit/maghand_bracket
#include <Wire.h>
#include <bluefruit.h>

extern "C" {
#include "mh_bracket.h"
}
#include "board_config.h"

// 6d61xxxx-6768-4e64-a5c1-0b7261636b74, least significant byte first as BLEUuid wants it
#define MH_UUID(x) {0x74, 0x6b, 0x63, 0x61, 0x72, 0x0b, 0xc1, 0xa5, \
                    0x64, 0x4e, 0x68, 0x67, (x) & 0xff, (x) >> 8, 0x61, 0x6d}
static const uint8_t SERVICE_UUID[16] = MH_UUID(0x0001);
static const uint8_t DATA_UUID[16] = MH_UUID(0x0002);
static const uint8_t CONTROL_UUID[16] = MH_UUID(0x0003);
static const uint8_t INFO_UUID[16] = MH_UUID(0x0004);

static BLEService service(SERVICE_UUID);
static BLECharacteristic data_chr(DATA_UUID);
static BLECharacteristic control_chr(CONTROL_UUID);
static BLECharacteristic info_chr(INFO_UUID);
static BLEDis dis;

static const size_t N_SENSORS = sizeof MH_SENSORS / sizeof MH_SENSORS[0];
static mh_sensor_slot slots[N_SENSORS];
static mh_mux mux;
static mh_bracket bracket;
static char serial[17];

// ---- the core's bus interface, on Wire -------------------------------------------------
static int wire_status(uint8_t rc)
{
    // endTransmission: 0 ok, 2 address NACK, 3 data NACK, 4 other, 5 timeout
    return rc == 0 ? MH_OK : rc == 2 ? MH_ENACK : MH_EBUS;
}

static int i2c_write(void *, uint8_t address, const uint8_t *data, size_t n)
{
    Wire.beginTransmission(address);
    Wire.write(data, n);
    return wire_status(Wire.endTransmission(true));
}

static int i2c_write_read(void *, uint8_t address, const uint8_t *w, size_t wn, uint8_t *r,
                          size_t rn)
{
    Wire.beginTransmission(address);
    Wire.write(w, wn);
    int rc = wire_status(Wire.endTransmission(false)); // repeated start
    if (rc != MH_OK)
        return rc;
    if (Wire.requestFrom(address, (uint8_t)rn) != rn)
        return MH_EBUS;
    for (size_t i = 0; i < rn; i++)
        r[i] = (uint8_t)Wire.read();
    return MH_OK;
}

static void i2c_recover(void *)
{
    // nine clocks by hand free a slave that holds SDA low, then a stop condition
    Wire.end();
    pinMode(PIN_WIRE_SCL, OUTPUT);
    pinMode(PIN_WIRE_SDA, INPUT_PULLUP);
    for (int i = 0; i < 9; i++) {
        digitalWrite(PIN_WIRE_SCL, LOW);
        delayMicroseconds(5);
        digitalWrite(PIN_WIRE_SCL, HIGH);
        delayMicroseconds(5);
    }
    pinMode(PIN_WIRE_SDA, OUTPUT); // STOP: SDA rises while SCL is high
    digitalWrite(PIN_WIRE_SDA, LOW);
    delayMicroseconds(5);
    digitalWrite(PIN_WIRE_SCL, HIGH);
    delayMicroseconds(5);
    digitalWrite(PIN_WIRE_SDA, HIGH);
    delayMicroseconds(5);
    Wire.begin();
    Wire.setClock(MH_I2C_HZ);
}

static void gpio_write(void *, uint8_t pin, bool high)
{
    digitalWrite(pin, high ? HIGH : LOW);
}

static const mh_i2c bus = {nullptr, i2c_write, i2c_write_read, i2c_recover};

// ---- the device clock: TIMER2 counting µs on 32 bits ------------------------------------
// (micros() of this core follows the 1024 Hz RTOS tick, or wraps every 67 s on the cycle
// counter: neither is the protocol's free-running 32-bit µs clock)
static void clock_begin()
{
    sd_clock_hfclk_request(); // the crystal, not the ±1.5 % RC oscillator, clocks the timer
    NRF_TIMER2->TASKS_STOP = 1;
    NRF_TIMER2->MODE = TIMER_MODE_MODE_Timer;
    NRF_TIMER2->BITMODE = TIMER_BITMODE_BITMODE_32Bit;
    NRF_TIMER2->PRESCALER = 4; // 16 MHz / 2^4 = 1 MHz
    NRF_TIMER2->TASKS_CLEAR = 1;
    NRF_TIMER2->TASKS_START = 1;
}

static uint32_t clock_us()
{
    NRF_TIMER2->TASKS_CAPTURE[0] = 1;
    return NRF_TIMER2->CC[0];
}

// ---- GATT ------------------------------------------------------------------------------
static void refresh_info()
{
    uint8_t info[MH_MAX_INFO];
    size_t n = mh_bracket_info(&bracket, info, sizeof info);
    info_chr.write(info, (uint16_t)n);
}

// Control writes arrive in the BLE task; they are handed to loop() so the bracket is only
// ever touched from one task (a command never lands in the middle of a tick).
static volatile bool command_pending = false;
static uint8_t command_bytes[8];
static uint16_t command_len, command_conn;

static void on_control(uint16_t conn, BLECharacteristic *, uint8_t *cmd, uint16_t len)
{
    if (command_pending)
        return; // one at a time: the client waits for each reply before the next command
    command_len = len < sizeof command_bytes ? len : sizeof command_bytes;
    memcpy(command_bytes, cmd, command_len);
    command_conn = conn;
    command_pending = true;
}

static void serve_command()
{
    if (!command_pending)
        return;
    uint8_t reply[8];
    size_t n = mh_bracket_command(&bracket, command_bytes, command_len, reply, sizeof reply);
    command_pending = false;
    refresh_info(); // rate and range in the info record follow the command
    control_chr.notify(command_conn, reply, (uint16_t)n);
}

static void on_connect(uint16_t conn)
{
    BLEConnection *c = Bluefruit.Connection(conn);
    c->requestMtuExchange(247); // frames of up to 226 bytes travel in one notification
    c->requestDataLengthUpdate();
    c->requestPHY();
}

static void on_disconnect(uint16_t, uint8_t)
{
    bracket.streaming = false; // sampling (and the sequence) goes on; START resumes
}

static void start_ble()
{
    // MTU 247 (a 226-byte frame in one notification), 7.5 ms events, 16 queued notifications
    Bluefruit.configPrphConn(247, 6, 16, 2);
    Bluefruit.begin();
    Bluefruit.Periph.setConnInterval(6, 12); // 7.5–15 ms: several frames per interval
    snprintf(serial, sizeof serial, "%08lx", (unsigned long)NRF_FICR->DEVICEID[0]);
    char name[24];
    snprintf(name, sizeof name, "MagHand-%s", serial);
    Bluefruit.setName(name);
    Bluefruit.Periph.setConnectCallback(on_connect);
    Bluefruit.Periph.setDisconnectCallback(on_disconnect);

    dis.setManufacturer("MagHand");
    dis.setModel(MH_MODEL);
    dis.setSerialNum(serial);
    dis.setFirmwareRev(MH_FIRMWARE_REV);
    dis.begin();

    service.begin();
    data_chr.setProperties(CHR_PROPS_NOTIFY);
    data_chr.setPermission(SECMODE_OPEN, SECMODE_NO_ACCESS);
    data_chr.setMaxLen(MH_MAX_FRAME);
    data_chr.begin();
    control_chr.setProperties(CHR_PROPS_WRITE | CHR_PROPS_NOTIFY);
    control_chr.setPermission(SECMODE_OPEN, SECMODE_OPEN);
    control_chr.setMaxLen(8);
    control_chr.setWriteCallback(on_control);
    control_chr.begin();
    info_chr.setProperties(CHR_PROPS_READ);
    info_chr.setPermission(SECMODE_OPEN, SECMODE_NO_ACCESS);
    info_chr.setMaxLen(MH_MAX_INFO); // ATT's limit; mh_bracket_begin checked the record fits
    info_chr.begin();
    refresh_info();

    Bluefruit.Advertising.addFlags(BLE_GAP_ADV_FLAGS_LE_ONLY_GENERAL_DISC_MODE);
    Bluefruit.Advertising.addService(service);
    Bluefruit.ScanResponse.addName();
    Bluefruit.Advertising.restartOnDisconnect(true);
    Bluefruit.Advertising.setInterval(32, 244); // 20 ms fast, then 152.5 ms
    Bluefruit.Advertising.setFastTimeout(30);
    Bluefruit.Advertising.start(0);
}

static void fail_forever()
{
    pinMode(LED_BUILTIN, OUTPUT);
    for (;;) {
        digitalWrite(LED_BUILTIN, !digitalRead(LED_BUILTIN));
        delay(100);
    }
}

void setup()
{
    Wire.begin();
    Wire.setClock(MH_I2C_HZ);
    for (uint8_t pin : MH_MUX_SELECT)
        pinMode(pin, OUTPUT);
    pinMode(MH_MUX_ENABLE, OUTPUT);
    mh_mux_init(&mux, mh_gpio{nullptr, gpio_write}, MH_MUX_SELECT, MH_MUX_ENABLE);

    for (size_t i = 0; i < N_SENSORS; i++) {
        slots[i].address = MH_SENSORS[i].address;
        slots[i].mux_channel = MH_SENSORS[i].channel;
        strncpy(slots[i].id, MH_SENSORS[i].id, MH_MAX_ID);
    }
    bracket.driver = &MH_PART;
    bracket.bus = &bus;
    bracket.mux = &mux;
    bracket.sensors = slots;
    bracket.n = (uint8_t)N_SENSORS;
    bracket.bus_hz = MH_I2C_HZ;
    bracket.imu = nullptr; // an IMU board would supply mh_imu here
    if (mh_bracket_begin(&bracket, MH_DEFAULT_RATE_HZ, MH_DEFAULT_RANGE) < 0)
        fail_forever(); // board_config.h describes a bracket that cannot work
    start_ble();
    clock_begin();
    // watchdog: a bus that hangs the Wire driver reboots the bracket (2 s); the reboot shows
    // on the server as a stream start
    NRF_WDT->CONFIG = WDT_CONFIG_SLEEP_Msk;
    NRF_WDT->CRV = 2 * 32768;
    NRF_WDT->RREN = 1;
    NRF_WDT->TASKS_START = 1;
}

// Whether a frame of n bytes travels in one notification on the current link: Bluefruit would
// split a longer one into MTU-sized pieces, which no receiver can decode.
static bool fits_link(size_t n)
{
    BLEConnection *c = Bluefruit.Connection(Bluefruit.connHandle());
    return c != nullptr && c->getMtu() >= n + 3;
}

void loop()
{
    NRF_WDT->RR[0] = WDT_RR_RR_Reload;
    serve_command();
    uint8_t frame[MH_MAX_FRAME];
    size_t n = mh_bracket_poll(&bracket, clock_us(), frame, sizeof frame);
    // notify() waits (up to 100 ms) while its queue is full: ticks missed meanwhile are lost
    // frames, a gap in the sequence the server counts
    if (n > 0 && Bluefruit.connected() && fits_link(n) && data_chr.notify(frame, (uint16_t)n))
        mh_bracket_delivered(&bracket);
}
